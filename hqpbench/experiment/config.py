"""The experiment file: YAML schema, validation with key paths, the resolved configuration.

Structure checks happen here (types, ranges, unknown keys); names that need the robot (frames,
links, joints) are checked when the experiment is built (``builder.py``), with the same key
paths. Nothing read from the file is ever executed: ``yaml.safe_load`` and plain data only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..exceptions import InputFileError
from ..hqp.level import MAX_RHO
from ..tasks.keys import KIND_FORMS, POSTURE_FORMS, REQUIRED  # noqa: F401 - the schema table's
from ..tasks.registry import problems as plugin_problems
from ..tasks.registry import task_types
from ..yamlio import Node, read_yaml, show
from .files import resolve_file
from .overrides import apply_overrides

WORKSPACE = 1e3  # [m] |coordinate| of a target, position or obstacle beyond this is refused
MAX_STEPS = 10_000_000
NAME_CHARS = 100  # task and level names label CSV columns and figures

TOP_KEYS = ("name", "description", "robot", "initial_posture", "dt", "steps", "duration", "obstacles",
            "constraints", "levels", "solver", "output", "can", "strict")
SHAPE_KEYS = ("name", "shape", "position", "rpy", "radius", "length", "half_extents")
# every default the loader applies, by key path: the schema table in the README is made from it
DEFAULTS: dict[str, Any] = {
    "name": "the file name without .yaml", "description": "", "initial_posture": "half_sitting",
    "obstacles": [], "constraints": [], "levels[].name": "level <i> (1-based)", "levels[].rho": 0.0,
    "levels[].hard": False,
    "solver.backend": "cvxpy", "solver.solver": None, "solver.min_norm": True, "output.dir": "runs",
    "strict": False,
}


@dataclass(frozen=True)
class TaskSpec:
    type: str
    name: str
    params: dict[str, Any]
    key: str  # key path in the file, e.g. levels[1].tasks[0]


@dataclass(frozen=True)
class LevelSpec:
    name: str
    rho: float
    tasks: tuple[TaskSpec, ...]
    key: str


@dataclass(frozen=True)
class ExperimentConfig:
    path: str
    data: dict  # the resolved document (after overrides), written to the run folder
    overrides: tuple[tuple[str, Any], ...]
    name: str
    description: str
    robot: str  # a shipped name or a path, resolved relative to the experiment file
    posture: Any  # "half_sitting", "neutral" or {"base": ..., "joints": {...}}
    dt: float
    steps: int
    obstacles: tuple[dict, ...]
    levels: tuple[LevelSpec, ...]  # the permanent constraints first, as level "constraints"
    solver: dict = field(default_factory=dict)
    output: dict = field(default_factory=dict)
    can: dict = field(default_factory=dict)
    strict: bool = False  # run exits 3 when a hard level was violated (as run --strict)


def _value(node: Node, kind: str, dt: float):
    if kind == "string":
        return node.string()
    if kind == "vec3":
        return node.vector(3, bound=WORKSPACE)
    if kind == "vec2":
        return node.vector(2, bound=WORKSPACE)
    if kind == "gain":
        return node.number(0.0, 1.0 / dt, lo_open=True)  # lambda dt <= 1 keeps the discrete ODI stable
    if kind == "positive":
        return node.number(0.0, lo_open=True)
    if kind == "nonnegative":
        return node.number(0.0)
    if kind == "number":
        return node.number()
    if kind == "boolean":
        return node.boolean()
    if kind == "strings":
        return [item.string() for item in node.items()]
    if kind == "com_mode":
        return node.string(("polygon", "point"))
    if kind == "pairs":
        pairs = []
        for item in node.items():
            names = item.items()
            if len(names) != 2:
                raise item.error(f"expected a pair [link, link_or_obstacle], got {show(item.value)}")
            a, b = names[0].string(), names[1].string()
            if a == b:
                raise item.error(f"a pair of {a!r} with itself: a link is always at distance 0 from itself")
            pairs.append([a, b])
        return pairs
    if kind == "posture":
        return _posture(node)
    raise AssertionError(kind)


def _posture(node: Node):
    if isinstance(node.value, str):
        if node.value not in ("half_sitting", "neutral"):
            raise node.error(f"expected {POSTURE_FORMS}; got {show(node.value)}")
        return node.value
    if not isinstance(node.value, dict):
        raise node.error(f"expected {POSTURE_FORMS}; got {show(node.value)}")
    node.mapping(("base", "joints"))
    base = node.get("base", "half_sitting").string(("half_sitting", "neutral"))
    joints = {name: value.number() for name, value in node.get("joints", {}).entries()}
    return {"base": base, "joints": joints}


def _valid_types() -> str:
    text = ", ".join(sorted(task_types()))
    left_out = plugin_problems()
    return text + (f" ({len(left_out)} task type plugin(s) left out: {left_out[0]})" if left_out else "")


def _task(node: Node, dt: float) -> TaskSpec:
    if not isinstance(node.value, dict):
        raise node.error("expected a task mapping with a type, e.g. {type: position, frame: r_hand, ...}")
    types = task_types()
    if not node.has("type"):
        raise node.error(f"missing required key; valid types: {_valid_types()}", node.child_key("type"))
    kind = node["type"].string()
    if kind not in types:
        try:
            node["type"].string(sorted(types))  # the one-line refusal, with a did-you-mean
        except InputFileError as exc:
            left_out = plugin_problems()
            if not left_out:
                raise
            raise InputFileError(exc.path, exc.key, f"{exc.message} ({len(left_out)} task type plugin(s) left out: "
                                                    f"{left_out[0]})") from None
    cls = types[kind].cls
    node.mapping(("type", "name", *cls.keys), required=[k for k, spec in cls.keys.items() if spec.required])
    params = {}
    for key, spec in cls.keys.items():
        params[key] = _value(node[key], spec.kind, dt) if node.has(key) and node.value[key] is not None else (
            None if spec.required else spec.default)
    problem = cls.check(params)
    if problem is not None:
        raise node.error(problem[1], node.child_key(problem[0]))
    name = node.get("name", cls.default_name(params)).string(max_length=NAME_CHARS)
    return TaskSpec(kind, name, params, node.key)


def task_schemas() -> dict[str, dict[str, tuple[str, object]]]:
    """Every task type's keys as (kind, default), hqpbench's own types first."""
    return {name: {k: (v.kind, v.default) for k, v in t.keys.items()} for name, t in task_types().items()}


def _obstacle(node: Node) -> dict:
    node.mapping(SHAPE_KEYS, required=("name", "shape"))
    out = {"name": node["name"].string(max_length=NAME_CHARS),
           "shape": node["shape"].string(("sphere", "capsule", "cylinder", "box", "plane"))}
    if node.has("position"):
        out["position"] = tuple(node["position"].vector(3, bound=WORKSPACE))
    if node.has("rpy"):
        out["rpy"] = tuple(node["rpy"].vector(3, bound=100.0))
    for key in ("radius", "length"):
        if node.has(key):
            out[key] = node[key].number(0.0, WORKSPACE, lo_open=True)
    if node.has("half_extents"):
        he = node["half_extents"]
        out["half_extents"] = tuple(he.vector(3, bound=WORKSPACE))
        if min(out["half_extents"]) <= 0:
            raise he.error("half extents must be > 0")
    needs = {"sphere": ("radius",), "capsule": ("radius", "length"), "cylinder": ("radius", "length"),
             "box": ("half_extents",), "plane": ()}[out["shape"]]
    for key in needs:
        if key not in out:
            raise node.error(f"a {out['shape']} needs {', '.join(needs)}", node.child_key(key))
    return out


CAN_KEYS = ("profile", "interface", "channel", "bitrate", "data_bitrate", "fd", "dbc", "eds", "mapping", "drives",
            "log", "speed", "reply_every", "allow_coarse", "closed_loop", "max_missing", "answer_timeout",
            "drive_model", "drive_models", "seed", "drop_rate", "answer_delay", "fault", "buses")
BUS_KEYS = ("channel", "joints")
DRIVE_KEYS = ("node", "counts_per_rad", "direction", "offset")
MAPPING_KEYS = ("command", "state", "position", "velocity", "counter")


def _drive_model(node: Node) -> dict:
    """A drive model (hqpbench.can.drive_model): lag, dead time, limits, quantisation, noise, backlash."""
    from ..can.drive_model import DriveModel

    node.mapping(DriveModel.keys())
    out = {}
    for key in DriveModel.keys():
        if node.has(key):
            out[key] = int(node[key].number(0, 10_000, integer=True)) if key == "dead_time" else \
                node[key].number(0.0, 1e9)
    return out


def can_section(node: Node) -> dict:
    """The ``can:`` section: bus, protocol and recording for ``hqpbench run --can``."""
    node.mapping(CAN_KEYS)
    out = {}
    for key in ("interface", "channel", "dbc", "eds", "log"):
        if node.has(key):
            out[key] = node[key].string()
    if node.has("profile"):
        from ..can.profiles import profile_names  # names only: no CAN package is imported

        out["profile"] = node["profile"].string(tuple(profile_names()))
    for key in ("bitrate", "data_bitrate"):
        if node.has(key):
            out[key] = int(node[key].number(1, 20_000_000, integer=True))
    if node.has("fd"):
        out["fd"] = node["fd"].boolean()
    if node.has("allow_coarse"):
        out["allow_coarse"] = node["allow_coarse"].boolean()
    if node.has("speed"):
        out["speed"] = None if node.value["speed"] is None else node["speed"].number(0.0, lo_open=True)
    if node.has("reply_every"):
        out["reply_every"] = int(node["reply_every"].number(1, 1_000_000, integer=True))
    if node.has("closed_loop"):
        out["closed_loop"] = node["closed_loop"].boolean()
    if node.has("max_missing"):
        out["max_missing"] = int(node["max_missing"].number(0, 1_000_000, integer=True))
    if node.has("answer_timeout"):
        out["answer_timeout"] = node["answer_timeout"].number(0.0, 60.0, lo_open=True)
    if node.has("seed"):
        out["seed"] = int(node["seed"].number(0, 2**32 - 1, integer=True))
    if node.has("drop_rate"):  # the emulator loses each answer frame with this probability (seeded)
        out["drop_rate"] = node["drop_rate"].number(0.0, 1.0)
    if node.has("answer_delay"):  # [s] dbc, fd: the emulator answers each SYNC this late
        out["answer_delay"] = node["answer_delay"].number(0.0, 10.0)
    if node.has("fault"):  # cia402: node NODE faults (or falls silent) at its CYCLE-th SYNC
        fault = node["fault"]
        fault.mapping(("node", "cycle", "kind"), required=("node", "cycle"))
        out["fault"] = (int(fault["node"].number(1, 127, integer=True)),
                        int(fault["cycle"].number(1, 10**9, integer=True)),
                        fault["kind"].string(("fault", "heartbeat")) if fault.has("kind") else "fault")
    if node.has("buses"):  # several buses: each a channel and the joints it carries (fnmatch patterns)
        out["buses"] = []
        for bus in node["buses"].items():
            bus.mapping(BUS_KEYS, required=BUS_KEYS)
            joints = bus["joints"].items()
            if not joints:
                raise bus.error("a bus carries at least one joint (a name or an fnmatch pattern)",
                                bus.child_key("joints"))
            out["buses"].append({"channel": bus["channel"].string(max_length=64),
                                 "joints": [j.string(max_length=200) for j in joints]})
        if not out["buses"]:
            raise node.error("give at least one bus, or drop can.buses", node.child_key("buses"))
    if node.has("drive_model"):
        out["drive_model"] = _drive_model(node["drive_model"])
    if node.has("drive_models"):  # fnmatch pattern -> the keys of drive_model, over it
        out["drive_models"] = {pattern: _drive_model(spec) for pattern, spec in node["drive_models"].entries()}
    if node.has("mapping"):
        out["mapping"] = {}
        commands: dict[str, str] = {}
        for joint, spec in node["mapping"].entries():
            spec.mapping(MAPPING_KEYS, required=("command",))
            # null: the message has no such signal (velocity, counter) or the joint no state frame
            out["mapping"][joint] = {k: None if spec.value[k] is None and k != "command" else spec[k].string()
                                     for k in MAPPING_KEYS if spec.has(k)}
            command = out["mapping"][joint]["command"]
            if command in commands:
                raise spec.error(f"joints {commands[command]!r} and {joint!r} are both mapped onto message "
                                 f"{command}; each joint needs its own command message", spec.child_key("command"))
            commands[command] = joint
    if node.has("drives"):  # cia402: joint -> {node, counts_per_rad, direction, offset}
        out["drives"], nodes = {}, {}
        for joint, spec in node["drives"].entries():
            spec.mapping(DRIVE_KEYS)
            entry = {}
            if spec.has("node"):
                entry["node"] = int(spec["node"].number(1, 127, integer=True))
                if entry["node"] in nodes:
                    raise spec.error(f"joints {nodes[entry['node']]!r} and {joint!r} are both on node {entry['node']}; "
                                     "a CANopen node id is one drive", spec.child_key("node"))
                nodes[entry["node"]] = joint
            if spec.has("counts_per_rad"):
                entry["counts_per_rad"] = spec["counts_per_rad"].number(1e-3, 1e9, lo_open=True)
            if spec.has("direction"):
                direction = spec["direction"].value
                if direction not in (1, -1) or isinstance(direction, bool):
                    raise spec.error(f"expected 1 or -1, got {show(direction)}", spec.child_key("direction"))
                entry["direction"] = int(direction)
            if spec.has("offset"):
                entry["offset"] = spec["offset"].number(-1e3, 1e3)
            out["drives"][joint] = entry
    for key in ("dbc", "eds"):
        if key in out:
            out[key] = resolve_file(f"can.{key}", out[key], Path(node.file).parent)
    return out


def load_experiment(path: str | Path, overrides=()) -> ExperimentConfig:
    """Read, override and validate an experiment file; every problem is one InputFileError."""
    path = Path(path)
    raw = read_yaml(path)
    overrides = tuple(overrides)
    if not isinstance(raw, dict):
        raise Node(raw, str(path)).error(f"expected a mapping with keys {', '.join(TOP_KEYS)}")
    data = apply_overrides(raw, list(overrides), str(path)) if overrides else raw
    root = Node(data, str(path)).mapping(TOP_KEYS, required=("robot", "dt", "levels"))
    dt = root["dt"].number(0.0, 1.0, lo_open=True)
    if root.has("steps") == root.has("duration"):
        raise root.error("give exactly one of steps (an integer) or duration [s]", "steps")
    if root.has("steps"):
        steps = int(root["steps"].number(1, MAX_STEPS, integer=True))
    else:
        duration = root["duration"].number(0.0, lo_open=True)
        planned = duration / dt  # may be inf: 1e308 / 1e-300
        if not planned <= MAX_STEPS:
            raise root.error(f"duration / dt = {planned:.3g} steps; at most {MAX_STEPS} (duration <= "
                             f"{MAX_STEPS * dt:g} s at dt = {dt:g} s)", "duration")
        steps = max(1, int(math.ceil(planned - 1e-9)))
    robot = resolve_file("robot", root["robot"].string(), path.parent)
    posture = _posture(root.get("initial_posture", DEFAULTS["initial_posture"]))
    obstacles = tuple(_obstacle(n) for n in root.get("obstacles", []).items())
    names = [o["name"] for o in obstacles]
    if len(set(names)) != len(names):
        raise root["obstacles"].error(f"obstacle names must be unique, got {names}")

    levels = []
    if root.has("constraints"):
        tasks = tuple(_task(n, dt) for n in root["constraints"].items())
        if tasks:
            levels.append(LevelSpec("constraints", 0.0, tasks, "constraints"))
    level_nodes = root["levels"].items()
    if not level_nodes:
        raise root["levels"].error("expected at least one level")
    for i, node in enumerate(level_nodes):
        node.mapping(("name", "rho", "hard", "tasks"), required=("tasks",))
        tasks = tuple(_task(n, dt) for n in node["tasks"].items())
        if not tasks:
            raise node["tasks"].error("a level needs at least one task")
        rho = node.get("rho", DEFAULTS["levels[].rho"]).number(0.0, MAX_RHO)
        node.get("hard", DEFAULTS["levels[].hard"]).boolean()  # read by the run's summary (violations)
        name = node.get("name", f"level {i + 1}").string(max_length=NAME_CHARS)
        if name in [lv.name for lv in levels]:
            raise node.error(f"level name {name!r} is used twice (or is the permanent constraints' name); give the "
                             "levels distinct names", node.child_key("name"))
        levels.append(LevelSpec(name, rho, tasks, node.key))
    task_names = [t.name for lv in levels for t in lv.tasks]
    for lv in levels:
        for t in lv.tasks:
            if task_names.count(t.name) > 1:
                raise root.error(f"task name {t.name!r} is used twice; give the tasks distinct names", f"{t.key}.name")

    solver = {key: DEFAULTS[f"solver.{key}"] for key in ("backend", "solver", "min_norm")}  # the design's QPs
    if root.has("solver"):
        node = root["solver"].mapping(("backend", "solver", "min_norm"))
        if node.has("backend"):
            from ..hqp.backends import available_backends

            solver["backend"] = node["backend"].string(available_backends())
        if node.has("solver") and node.value["solver"] is not None:
            solver["solver"] = node["solver"].string()
        if node.has("min_norm"):
            solver["min_norm"] = node["min_norm"].boolean()
    output = {"dir": DEFAULTS["output.dir"]}
    if root.has("output"):
        node = root["output"].mapping(("dir",))
        if node.has("dir"):
            output["dir"] = node["dir"].string()
    can = can_section(root.get("can", {})) if root.has("can") and root.value["can"] is not None else {}
    # the resolved document names files absolutely, so that a run folder is read from anywhere
    data = dict(data)
    data["robot"] = robot
    for key in ("dbc", "eds"):
        if key in can:
            data["can"] = {**data["can"], key: can[key]}
    return ExperimentConfig(
        path=str(path), data=data, overrides=overrides, name=root.get("name", path.stem).string(max_length=NAME_CHARS),
        description=root.get("description", DEFAULTS["description"]).string(), robot=robot, posture=posture, dt=dt,
        steps=steps, obstacles=obstacles, levels=tuple(levels), solver=solver, output=output, can=can,
        strict=root.get("strict", DEFAULTS["strict"]).boolean(),
    )
