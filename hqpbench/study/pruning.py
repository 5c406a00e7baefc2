"""Pruning a tuning's trials: intermediate objective values every ``every`` steps, Optuna's
pruner decides, and a trial that cannot win stops early as "pruned".

The decision is taken in the worker, which has the running trial, against a copy of the
study as it was when the trial was asked (every trial told before, with its intermediate
values and its pruner's bookkeeping; trials not told yet are placeholders that every pruner
ignores). Since trials are asked in batches and told in trial order, that copy, and so every
decision, is the same on any engine and any number of workers. The client then records the
trial's intermediate values in the study (``trial.report``) and tells it PRUNED or COMPLETE.

The intermediate value at step k is the objective metric reduced over the series so far
(``time_to`` of a field that has held until now is k dt), computed from the step callback:
so the objective must be a metric of the ``tasks``, ``margins`` or ``qdot`` series, or the run
facts ``steps`` / ``duration``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import RunPruned
from ..run_folder import Series
from ..yamlio import Node, show

KINDS = ("none", "median", "successive_halving", "hyperband")
PRUNABLE_SERIES = ("tasks", "margins", "qdot")
PRUNABLE_FACTS = ("steps", "duration")
MAX_REPORTS = 10_000


@dataclass(frozen=True)
class PrunerSpec:
    """``pruner:`` of a tuning file (steps are control steps of the experiment)."""

    kind: str = "none"
    every: int | None = None  # report every N steps; None: a twentieth of the run
    warmup: int = 0  # median: no pruning before this step
    startup: int = 5  # median: no pruning until this many trials completed
    min_resource: int | None = None  # successive halving, hyperband: the first rung [steps]; None: every
    reduction_factor: int | None = None  # None: 4 (successive halving), 3 (hyperband)

    def interval(self, steps: int) -> int:
        return self.every if self.every is not None else max(1, steps // 20)


def pruner_spec(node: Node) -> PrunerSpec:
    if node.value is None:
        return PrunerSpec()
    if isinstance(node.value, str):
        return PrunerSpec(node.string(KINDS))
    node.mapping(("kind", "every", "warmup", "startup", "min_resource", "reduction_factor"), required=("kind",))
    kind = node["kind"].string(KINDS)
    allowed = {"none": (), "median": ("warmup", "startup"),
               "successive_halving": ("min_resource", "reduction_factor"),
               "hyperband": ("min_resource", "reduction_factor")}[kind]
    for key in ("warmup", "startup", "min_resource", "reduction_factor"):
        if node.has(key) and key not in allowed:
            raise node.error(f"does not apply to the {kind} pruner (it takes: "
                             f"{', '.join(('every', *allowed)) if kind != 'none' else 'nothing'})", node.child_key(key))

    def count(key, low, default):
        return int(node[key].number(low, 10**9, integer=True)) if node.has(key) else default

    return PrunerSpec(kind, every=count("every", 1, None), warmup=count("warmup", 0, 0),
                      startup=count("startup", 0, 5), min_resource=count("min_resource", 1, None),
                      reduction_factor=count("reduction_factor", 2, None))


def check_objective(spec: PrunerSpec, objectives, metrics, node: Node) -> None:
    """Pruning needs one objective whose value can be computed while the run goes."""
    if spec.kind == "none":
        return
    if len(objectives) != 1:
        raise node.error(f"pruning needs exactly one objective (Optuna prunes single-objective studies); "
                         f"this tuning has {len(objectives)}: remove pruner or keep one objective")
    found = {m.name: m for m in metrics}[objectives[0].metric]
    if found.run is not None and found.run not in PRUNABLE_FACTS:
        raise node.error(f"pruning reduces the objective while the run goes; {found.name} is the run fact "
                         f"{show(found.run)}, known only at the end (prunable: {', '.join(PRUNABLE_FACTS)}, or a "
                         f"metric of the series {', '.join(PRUNABLE_SERIES)})")
    if found.series is not None and found.series not in PRUNABLE_SERIES:
        raise node.error(f"pruning reduces the objective while the run goes; {found.name} is on the "
                         f"{found.series} series, which the step callback does not see (prunable series: "
                         f"{', '.join(PRUNABLE_SERIES)})")
    if found.series == "qdot" and found.column != "all":
        raise node.error(f"pruning on qdot reduces column all (the command's norm), not {show(found.column)}")


def make_pruner(optuna, spec: PrunerSpec, steps: int):
    every = spec.interval(steps)
    if spec.kind == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=spec.startup, n_warmup_steps=spec.warmup)
    if spec.kind == "successive_halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource=spec.min_resource or every,
                                                      reduction_factor=spec.reduction_factor or 4)
    if spec.kind == "hyperband":
        return optuna.pruners.HyperbandPruner(min_resource=spec.min_resource or every, max_resource=steps,
                                              reduction_factor=spec.reduction_factor or 3)
    return optuna.pruners.NopPruner()


@dataclass(frozen=True)
class PruneTask:
    """What a worker needs to decide, picklable: the pruner, the objective, and the study's
    told trials when this one was asked (number -> state, value, intermediate values, pruner
    bookkeeping)."""

    spec: PrunerSpec
    study_name: str
    number: int
    direction: str
    metric: object  # study.metrics.Metric
    steps: int
    history: tuple  # ((number, "COMPLETE" | "PRUNED", value or None, ((step, value), ...), attrs), ...)


def history_of(study) -> tuple:
    import optuna

    states = optuna.trial.TrialState
    out = []
    for t in study.get_trials(deepcopy=False, states=(states.COMPLETE, states.PRUNED)):
        out.append((t.number, t.state.name, t.value if t.state == states.COMPLETE else None,
                    tuple(sorted(t.intermediate_values.items())), dict(t.user_attrs.get("pruner_attrs", {}))))
    return tuple(out)


class _PartialRun:
    """The series a step callback has seen, shaped as ``RunFolder`` gives them to metrics."""

    status = "running"

    def __init__(self, dt: float):
        self.dt = dt
        self.steps = 0
        self._rows: dict[str, list] = {"tasks": [], "margins": [], "qdot": []}
        self._names: dict[str, list] = {}

    def add(self, info) -> None:
        k = info.step
        for name, values in (("tasks", info.residuals), ("margins", info.margins)):
            self._names.setdefault(name, list(values))
            self._rows[name].append([k * self.dt, *values.values()])
        qdot = np.asarray(info.qdot, dtype=float)
        self._names.setdefault("qdot", [f"qdot{i}" for i in range(len(qdot))])  # column all only
        self._rows["qdot"].append([k * self.dt, *qdot])
        self.steps = k + 1

    def series(self, name):
        header = ["t", *self._names.get(name, [])]
        rows = self._rows[name]
        return Series(header, np.asarray(rows, dtype=float).reshape(len(rows), len(header)))


class Pruning:
    """The worker's side: a step callback that reports and raises ``RunPruned`` when told to."""

    def __init__(self, task: PruneTask, dt: float):
        import optuna

        from .metrics import evaluate

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self.task, self.dt, self._evaluate = task, dt, evaluate
        self.every = task.spec.interval(task.steps)
        states = optuna.trial.TrialState
        self.study = optuna.create_study(study_name=task.study_name, direction=task.direction,
                                         pruner=make_pruner(optuna, task.spec, task.steps),
                                         sampler=optuna.samplers.RandomSampler(seed=0))
        told = {h[0]: h for h in task.history}
        for number in range(task.number):  # the same trial numbers as the study (hyperband's brackets)
            h = told.get(number)
            if h is None:  # failed, or asked in the same batch: every pruner ignores a FAIL
                self.study.add_trial(optuna.trial.create_trial(state=states.FAIL))
                continue
            _, state, value, inter, attrs = h
            self.study.add_trial(optuna.trial.create_trial(
                state=states[state], value=value, intermediate_values=dict(inter), system_attrs=dict(attrs)))
        self.trial = self.study.ask()
        self.reported: list[tuple[int, float]] = []
        self.run = _PartialRun(dt)

    def __call__(self, info) -> None:
        self.run.add(info)
        done = info.step + 1
        if done % self.every or done >= info.steps or len(self.reported) >= MAX_REPORTS:
            return
        value = self._evaluate(self.run, (self.task.metric,))[self.task.metric.name]
        if not math.isfinite(value):
            return
        self.trial.report(value, done)
        self.reported.append((done, float(value)))
        if self.trial.should_prune():
            raise RunPruned(f"pruned at step {done} (t = {done * self.dt:g} s): {self.task.metric.name} = "
                            f"{value:.6g} so far, by the {self.task.spec.kind} pruner")

    def attrs(self) -> dict:
        """The pruner's bookkeeping of this trial (successive halving's rungs), for the next copies."""
        frozen = self.study.get_trials(deepcopy=False)[-1]
        return {k: v for k, v in frozen.system_attrs.items() if isinstance(v, (int, float, str, bool))}
