"""The experiment file's schema as a table (``hqpbench schema``), made from the loader's own
tables (the task types' declarations in the registry, DEFAULTS, KIND_FORMS), so that the docs'
copy cannot drift. Plugin task types appear too, marked with their package."""

from __future__ import annotations

from ..tasks.registry import task_types
from .config import CAN_KEYS, DEFAULTS, KIND_FORMS, POSTURE_FORMS, REQUIRED, TOP_KEYS

TOP = {  # key -> (forms, meaning)
    "name": ("text", "names the run folder and the figures"),
    "description": ("text", "one line shown by `hqpbench experiments`"),
    "robot": ("hrp2_standin, xarm6, panda, kuka_iiwa, or a description .yaml / .urdf path (relative to the file; "
              "pybullet_data:REL inside pybullet_data)",
              "the robot"),
    "initial_posture": (POSTURE_FORMS, "q at t = 0; half_sitting is the description's pose, which is neutral "
                        "for a bare URDF; neutral puts every joint at 0 clipped into its limits (Panda's joint 4 "
                        "lands on its limit)"),
    "dt": ("number in (0, 1] [s]", "control period"),
    "steps": ("integer in [1, 10000000]", "steps to run (give steps or duration)"),
    "duration": ("number > 0 [s], at most 10000000 dt", "time to run (give steps or duration)"),
    "obstacles": ("list of {name, shape: sphere, capsule, cylinder, box or plane, position, rpy, radius, length, "
                  "half_extents}", "static obstacles"),
    "constraints": ("list of tasks", "the permanent level 0 (rho 0)"),
    "levels": ("list of {name, rho (number in [0, 1000]), hard (true or false), tasks}",
               "levels by decreasing priority"),
    "solver": ("{backend: a backend name, solver: a QP solver name, min_norm: true or false}", "the solver"),
    "output": ("{dir: folder}", "parent folder of the run folder"),
    "can": (f"{{{', '.join(CAN_KEYS)}}}", "CAN streaming (see the CAN section)"),
    "strict": ("true or false", "run exits 3 when a hard level was violated, as run --strict does"),
}
SUBKEYS = {  # key -> {sub key: meaning}
    "levels": {"levels[].name": "labels columns and figures",
               "levels[].rho": "regularisation of eq. (49), cost rho^2 ||x||^2; 0: none (the paper's Algorithm 1)",
               "levels[].hard": "its inequality rows are watched like the constraints': a violation is listed in "
                                "the summary (and fails run --strict)"},
    "solver": {"solver.backend": "cvxpy (the design's formulation), direct (dense QP data, faster), compiled "
                                 "(direct's cascade in C), daqp-h (DAQP's hierarchical solve, rho = 0 only), or a "
                                 "plugin's (hqpbench solvers lists those installed)",
               "solver.solver": "none: the backend's default (DAQP for cvxpy, daqp for direct)",
               "solver.min_norm": "a final minimal-norm step among all optimal solutions"},
    "output": {"output.dir": "relative to the working directory"},
}
REQUIRED_TOP = ("robot", "dt", "levels")


def _default_name(kind: str, info) -> str:
    """A task type's default name, shown with a placeholder for each of its keys (``<frame>``): a
    plugin's ``default_name`` may read any of them (docs/plugins.md); one that fails with them
    is shown as ``<kind>``, not a traceback for every type."""
    try:
        return str(info.cls.default_name({key: f"<{key}>" for key in info.keys}))
    except Exception:  # noqa: BLE001 - a plugin's defect; the table goes on
        return f"<{kind}>"


def _default(value) -> str:
    if value is REQUIRED:
        return "required"
    if value is None:
        return "none"
    if isinstance(value, bool):
        return str(value).lower()
    if value == "" or value == []:
        return "empty"
    return f"`{value}`" if not isinstance(value, str) or " " not in value else value


def schema_table() -> str:
    """Markdown: every key of an experiment file, its valid forms and its default."""
    lines = ["| key | valid forms | default | meaning |", "|---|---|---|---|"]
    for key in TOP_KEYS:
        forms, meaning = TOP[key]
        default = "required" if key in REQUIRED_TOP else ("one of steps, duration" if key in ("steps", "duration")
                                                          else _default(DEFAULTS.get(key)))
        lines.append(f"| `{key}` | {forms} | {default} | {meaning} |")
        for sub, sub_meaning in SUBKEYS.get(key, {}).items():
            lines.append(f"| `{sub}` | | {_default(DEFAULTS[sub])} | {sub_meaning} |")
    lines += ["", "| task type | key | valid forms | default | meaning |", "|---|---|---|---|---|"]
    for kind, info in task_types().items():
        origin = "" if info.source == "hqpbench" else f" (plugin: {info.source} {info.version or ''})".rstrip()
        summary = info.cls.summary + origin
        named = _default_name(kind, info)
        lines.append(f"| `{kind}` | `name` | text | `{named}` | {summary} |")
        for key, spec in info.keys.items():
            shown = spec.absent if spec.absent is not None else _default(spec.default)
            unit = f" [{spec.unit}]" if spec.unit else ""
            lines.append(f"| | `{key}` | {KIND_FORMS[spec.kind]} | {shown} | {spec.meaning}{unit} |")
    return "\n".join(lines) + "\n"
