"""Sweep and tuning files: validated before anything runs, every problem one InputFileError.

Both name a base experiment and the parameters to vary; a sweep says how to sample them, a
tuning file which metrics to optimise under which constraints. See ``hqpbench schema`` and
the README for the keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..exceptions import InputFileError
from ..experiment.config import load_experiment
from ..experiment.files import absolute_paths
from ..experiment.overrides import apply_overrides
from ..experiment.shipped import experiment_path
from ..yamlio import Node, read_yaml, show
from . import space
from .metrics import Metric, metrics
from .pruning import PrunerSpec, check_objective, pruner_spec

COMMON_KEYS = ("name", "description", "experiment", "set", "parameters", "metrics", "output", "engine", "store",
               "loop")
LOOPS = ("open", "closed")  # closed: each variant through its can: profile's emulated joints
#: what a study keeps of each variant: full (streams and CSV copies), series (the streams: every
#: reader works, `hqpbench export` writes the CSVs), metrics (the results row and summary only)
STORES = ("full", "series", "metrics")
SWEEP_KEYS = (*COMMON_KEYS, "sample", "samples", "seed")
TUNE_KEYS = (*COMMON_KEYS, "objectives", "constraints", "trials", "batch", "seed", "sampler", "start", "pruner")
SAMPLERS = ("tpe", "nsga2", "random")
MAX_TRIALS = 100_000
MAX_WORKERS = 1024
NOT_MET = 1e300  # the violation of a constraint whose metric has no finite value


@dataclass(frozen=True)
class Engine:
    """Where variants run: a local process pool (``workers``) or a Dask scheduler's address."""

    workers: int | None = None  # None: the machine's cores
    scheduler: str | None = None  # tcp://HOST:8786
    tls: object = None  # study.engine.TLSFiles for a tls:// scheduler


@dataclass(frozen=True)
class Objective:
    metric: str
    direction: str  # minimize | maximize


@dataclass(frozen=True)
class Constraint:
    metric: str
    max: float | None = None
    min: float | None = None

    def violation(self, value: float) -> float:
        """<= 0 when the constraint holds (Optuna's convention). A metric with no finite value
        counts as violated by NOT_MET, a finite number so that Optuna's storage keeps it."""
        if not math.isfinite(value):
            return NOT_MET
        return value - self.max if self.max is not None else self.min - value


@dataclass(frozen=True)
class StudySpec:
    """What sweeps and tunings share."""

    path: str  # the sweep or tuning file
    kind: str  # sweep | tune
    data: dict  # the file as read
    name: str
    description: str
    experiment: str  # the base experiment file
    fixed: tuple[tuple[str, object], ...]  # overrides applied to every variant
    parameters: tuple[space.Parameter, ...]
    metrics: tuple[Metric, ...]
    output_dir: str
    engine: Engine
    seed: int = 0
    store: str = "series"
    loop: str = "open"  # closed: every variant runs closed through emulated joints (experiment.emulated)


@dataclass(frozen=True)
class SweepSpec(StudySpec):
    sample: str = "grid"
    samples: int | None = None
    variants: tuple[dict, ...] = field(default=())


@dataclass(frozen=True)
class TuneSpec(StudySpec):
    objectives: tuple[Objective, ...] = ()
    constraints: tuple[Constraint, ...] = ()
    trials: int = 20
    batch: int = 1
    sampler: str = "tpe"
    start: str = "experiment"  # experiment: the first trial is the experiment's own values; none
    pruner: PrunerSpec = field(default_factory=PrunerSpec)  # none: every trial runs to its end
    steps: int = 0  # the base experiment's steps (with set:), for the pruner's report interval


def _engine(node: Node, folder: Path) -> Engine:
    if node.value is None:
        return Engine()
    node.mapping(("workers", "scheduler", "tls"))
    workers = int(node["workers"].number(1, MAX_WORKERS, integer=True)) if node.has("workers") else None
    scheduler = node["scheduler"].string(max_length=500) if node.has("scheduler") else None
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
        raise node["scheduler"].error(f"expected a Dask scheduler address such as tcp://HOST:8786, got "
                                      f"{show(scheduler)}")
    tls = None
    if node.has("tls"):
        from .engine import TLSFiles

        sub = node["tls"].mapping(("ca", "cert", "key"), required=("ca", "cert", "key"))
        files = {}
        for key in ("ca", "cert", "key"):  # relative to the study file
            given = Path(sub[key].string(max_length=4096))
            found = given if given.is_absolute() else folder / given
            if not found.is_file():
                raise sub[key].error(f"no such file {found} (a PEM file; relative paths start at the file's folder)")
            files[key] = str(found.resolve())
        if scheduler is None or not scheduler.startswith("tls://"):
            raise node["tls"].error("TLS certificates need a scheduler: tls://HOST:PORT")
        tls = TLSFiles(**files)
    return Engine(workers, scheduler, tls)


def shrunk(raw, overrides=(), **counts):
    """The study file's data with the command line's ``--set`` added to its ``set:`` and its
    ``samples``/``trials`` replaced (None: kept): the folder then records what really ran."""
    if not isinstance(raw, dict) or (not overrides and all(v is None for v in counts.values())):
        return raw
    raw = dict(raw)
    if overrides:
        fixed = raw.get("set") if isinstance(raw.get("set"), dict) else {}
        raw["set"] = {**fixed, **dict(overrides)}
    raw.update({k: v for k, v in counts.items() if v is not None})
    return raw


def _common(path: Path, kind: str, keys: tuple[str, ...], need_num: bool, edit=None) -> tuple[Node, dict]:
    raw = read_yaml(path)
    if edit is not None:
        raw = edit(raw)
    root = Node(raw, str(path))
    if not isinstance(raw, dict):
        raise root.error(f"expected a {kind} file: a mapping with keys {', '.join(sorted(keys))}")
    root.mapping(keys, required=("experiment", "parameters", "metrics"))
    base = root["experiment"].string(max_length=4096)
    candidate = Path(base) if Path(base).is_absolute() else path.parent / base
    try:
        resolved = candidate if candidate.is_file() else experiment_path(base)
    except InputFileError as exc:
        raise root.error(exc.message, "experiment") from None
    if not resolved.is_file():
        raise root.error(f"no experiment file {candidate} (relative paths start at the {kind} file's folder)",
                         "experiment")
    fixed = ()
    if root.has("set") and root.value["set"] is not None:
        fixed = tuple((key, sub.value) for key, sub in root["set"].entries())
    params = space.parameters(root["parameters"], need_num)
    keys_seen = [p.key for p in params]
    clash = sorted(set(keys_seen) & {k for k, _ in fixed})
    if clash:
        raise root["set"].error(f"{clash[0]} is both set and a parameter; remove one", root["set"].child_key(clash[0]))
    found = metrics(root["metrics"])
    # relative to the working directory, as an experiment's output.dir: a shipped study run by
    # name must not write into the installed package
    output = str(Path("sweeps" if kind == "sweep" else "tunes").resolve())
    if root.has("output"):
        node = root["output"].mapping(("dir",))
        if node.has("dir"):
            output = str(Path(node["dir"].string(max_length=4096)).resolve())
    common = dict(path=str(path), kind=kind, data=raw, name=root.get("name", path.stem).string(max_length=100),
                  description=root.get("description", "").string(), experiment=str(resolved), fixed=fixed,
                  parameters=params, metrics=found, output_dir=output,
                  engine=_engine(root.get("engine"), path.parent),
                  seed=int(root.get("seed", 0).number(0, 2**32 - 1, integer=True)),
                  store=root.get("store", "series").string(STORES),
                  loop=root.get("loop", "open").string(LOOPS))
    _check_experiment(root, common)
    return root, common


def _check_experiment(root: Node, common: dict) -> None:
    """The base experiment with the fixed overrides, and each parameter's extreme or listed
    values one at a time, are valid experiments; the metrics name real columns."""
    from ..experiment.runner import series_columns
    from .metrics import check_columns

    base, fixed = common["experiment"], list(common["fixed"])
    try:
        config = load_experiment(base, fixed)
    except InputFileError as exc:  # one line, not nested: the experiment's key, and where the set: came from
        origin = f" (with set: of {root.file})" if fixed else f" (experiment of {root.file})"
        raise InputFileError(exc.path + origin, exc.key, exc.message) from None
    for p in common["parameters"]:
        probe = p.values if not p.is_range else ([int(p.low), int(p.high)] if p.integer else [p.low, p.high])
        for value in probe:
            try:
                load_experiment(base, [*fixed, (p.key, value)])
            except InputFileError as exc:
                raise root.error(f"value {show(value)}: {exc}", f"parameters.{p.key}") from None
    check_columns(common["metrics"], series_columns(config, common["loop"] == "closed"), root["metrics"])


def load_sweep(path: str | Path, overrides=(), samples: int | None = None, store: str | None = None) -> SweepSpec:
    """A sweep file; ``overrides`` (``--set``) go to its base experiment, ``samples`` caps the
    variants (grid and zip: the first N in order; random and lhs: N drawn)."""
    path = Path(path)

    def edit(raw):
        return shrunk(raw, overrides, samples=samples, store=store)

    raw = edit(read_yaml(path))
    sample = "grid"
    if isinstance(raw, dict) and "sample" in raw:
        sample = Node(raw, str(path))["sample"].string(space.SAMPLES)
    root, common = _common(path, "sweep", SWEEP_KEYS, need_num=sample == "grid", edit=edit)
    samples = int(root["samples"].number(1, space.MAX_VARIANTS, integer=True)) if root.has("samples") else None
    found = space.variants(common["parameters"], sample, samples, common["seed"], root)
    if samples is not None and sample in ("grid", "zip"):
        found = found[:samples]  # a grid's first N variants
    if not found:
        raise root["parameters"].error("the parameters give no variant")
    return SweepSpec(**common, sample=sample, samples=samples, variants=tuple(found))


def load_tune(path: str | Path, overrides=(), trials: int | None = None, store: str | None = None,
              pruner: str | None = None) -> TuneSpec:
    """A tuning file; ``overrides`` (``--set``) go to its base experiment, ``trials`` replaces its
    budget, ``pruner`` (a kind) its pruner."""
    path = Path(path)

    def edit(raw):
        raw = shrunk(raw, overrides, trials=trials, store=store)
        if pruner is not None and isinstance(raw, dict):  # the kind replaced, the file's options kept
            given = raw.get("pruner")
            raw = dict(raw, pruner={**given, "kind": pruner} if isinstance(given, dict) and pruner != "none"
                       else pruner)
        return raw

    root, common = _common(path, "tune", TUNE_KEYS, need_num=False, edit=edit)
    names = [m.name for m in common["metrics"]]
    objectives = []
    for node in root["objectives"].items() if root.has("objectives") else []:
        node.mapping(("metric", "direction"), required=("metric",))
        objectives.append(Objective(node["metric"].string(names), node.get("direction", "minimize").string(
            ("minimize", "maximize"))))
    if not objectives:
        raise root.error("expected objectives: a list of {metric: NAME, direction: minimize|maximize}", "objectives")
    constraints = []
    for node in root["constraints"].items() if root.has("constraints") and root.value["constraints"] else []:
        node.mapping(("metric", "max", "min"), required=("metric",))
        if node.has("max") == node.has("min"):
            raise node.error("a constraint gives exactly one of max or min")
        bound = "max" if node.has("max") else "min"
        constraints.append(Constraint(node["metric"].string(names), **{bound: node[bound].number()}))
    sampler_default = "tpe" if len(objectives) == 1 else "nsga2"
    for p in common["parameters"]:
        if p.values is not None and not all(v is None or isinstance(v, (bool, int, float, str)) for v in p.values):
            raise root["parameters"].error("a tuned list of values holds numbers, strings, booleans or null "
                                           "(Optuna's categorical choices)", f"parameters.{p.key}")
    pruning = pruner_spec(root["pruner"]) if root.has("pruner") else PrunerSpec()
    check_objective(pruning, objectives, common["metrics"], root["pruner"] if root.has("pruner") else root)
    return TuneSpec(
        **common, objectives=tuple(objectives), constraints=tuple(constraints), pruner=pruning,
        steps=load_experiment(common["experiment"], list(common["fixed"])).steps,
        trials=int(root.get("trials", 20).number(1, MAX_TRIALS, integer=True)),
        batch=int(root.get("batch", 2).number(1, MAX_WORKERS, integer=True)),
        sampler=root.get("sampler", sampler_default).string(SAMPLERS),
        start=root.get("start", "experiment").string(("experiment", "none")),
    )


def variant_document(spec: StudySpec, values: dict) -> dict:
    """The base experiment's document with the fixed overrides and these values applied: a
    ready-to-run experiment file (used for the best trials of a tuning)."""
    raw = read_yaml(spec.experiment)
    doc = apply_overrides(raw, [*spec.fixed, *values.items()], spec.experiment)
    # files the experiment names relative to itself, named absolutely: the file may be run from anywhere
    doc = absolute_paths(doc, Path(spec.experiment).parent)
    return doc


def base_values(spec: StudySpec) -> dict:
    """Each parameter's value in the base experiment (after the fixed overrides), where it has one."""
    from ..experiment.overrides import key_tokens

    doc = apply_overrides(read_yaml(spec.experiment), list(spec.fixed), spec.experiment)
    out = {}
    for p in spec.parameters:
        node = doc
        try:
            for token in key_tokens(p.key):
                node = node[token]
        except (KeyError, IndexError, TypeError):
            continue
        out[p.key] = node
    return out
