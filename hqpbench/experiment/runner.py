"""The control loop of ``hqpbench run``: solve the stack, step the kinematic robot, record.

Each step k: the model is at q_k; every task gives its rows (``build``: Jacobians, closest
points, level assembly), the hierarchy is solved (``solve``), q_k+1 = q_k + qdot_k dt is set
(``kinematics``: one PyBullet FK pass). Whatever happens, the run folder is written with
every step computed so far and a status: completed, failed (solver failure, non-finite
velocity) or interrupted (Ctrl-C).
"""

from __future__ import annotations

import logging
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import run_folder as rf
from ..exceptions import (
    HQPBenchError,
    InputFileError,
    LevelSolveError,
    RunFolderError,
    RunPruned,
    SolverNotAvailableError,
)
from ..hqp import HierarchicalSolver, active_rows
from ..hqp.interior import sets_without_interior
from ..hqp.stack import stack_shape
from ..stackfile import stack_document
from ..tasks import build_levels
from ..tasks.base import one_configuration
from .builder import Experiment, build_experiment
from .cache import RunCache
from .config import ExperimentConfig
from .interrupts import RunInterrupted, interrupt_signals, signal_name
from .manifest import software
from .scene import SceneRecorder, build_scene

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunResult:
    path: Path
    status: str
    steps: int  # solved steps
    summary: dict
    error: str | None = None


@dataclass(frozen=True)
class StepInfo:
    """What a step callback sees: the residuals at q_k, and the command it produced."""

    step: int
    steps: int
    residuals: dict[str, float]
    qdot: np.ndarray  # (nq,) qdot_k
    q_next: np.ndarray  # (nq,) q_k+1 = q_k + qdot_k dt
    levels: tuple = ()  # the stack of Levels solved for qdot_k (read-only arrays)
    margins: dict = field(default_factory=dict)  # inequality task -> margin at q_k (the margins series)


class _Recorder:
    """Appends each state and step to the run folder's streams as it is computed."""

    def __init__(self, exp: Experiment, writer: rf.RunWriter, scene: SceneRecorder, record_stacks: bool = False):
        self.exp, self.writer, self.scene, self.record_stacks = exp, writer, scene, record_stacks
        self.tasks = [task for _, task in exp.tasks]
        self.inequalities = [i for i, task in enumerate(self.tasks) if task.kind == "inequality"]
        self.names = [task.name for task in self.tasks]
        self.done = 0  # solved steps
        self.residual_time = self.record_time = 0.0  # [s] of the last state
        self.margins: dict[str, float] = {}  # of the last state, by inequality task
        self.failed = None  # the levels of the step whose solve failed

    def state(self) -> dict[str, float]:
        t0 = time.perf_counter()
        measures = [task.measures() for task in self.tasks]  # (residual, margin), one f or g each
        t1 = time.perf_counter()
        residuals = [r for r, _ in measures]
        self.margins = {self.names[i]: measures[i][1] for i in self.inequalities}
        shapes, frames = self.scene.poses()
        extra = {"pairs": self.scene.pair_rows()} if self.scene.pair_names else {}
        self.writer.state(q=self.exp.model.q, tasks=residuals, margins=[measures[i][1] for i in self.inequalities],
                          shapes=shapes, frames=frames, **extra)
        self.residual_time, self.record_time = t1 - t0, time.perf_counter() - t1
        return dict(zip(self.names, residuals))

    def step(self, qdot, levels, values, fallbacks, timing, tracking=None, no_interior=None) -> None:
        t0 = time.perf_counter()
        Cq = [lv.C @ qdot for lv in levels]
        room = [lv.d - c for lv, c in zip(levels, Cq)]  # d - C qdot: >= 0 where a row holds
        # saturated = active, by the solver reports' threshold (hqp.VIOLATION_TOL)
        saturated = [int(np.count_nonzero(active_rows(c, lv.d))) for lv, c in zip(levels, Cq)]
        worst = [float(r.min()) if r.size else float("nan") for r in room]
        record = self.record_time + (time.perf_counter() - t0)
        kinematics, build, solve = timing
        extra = {"stacks": np.concatenate([a.ravel() for lv in levels for a in (lv.A, lv.b, lv.C, lv.d)])} \
            if self.record_stacks else {}
        rows = rf.LevelRows(tuple(values), tuple(saturated), tuple(worst), tuple(fallbacks),
                            None if no_interior is None else tuple(no_interior))
        self.writer.step(qdot=qdot, levels=rows,
                         timing=rf.TimingRow(kinematics, build, solve, self.residual_time, record), **extra,
                         **(tracking or {}))
        self.done += 1


def _streams(exp: Experiment, scene: SceneRecorder, record_stacks: bool, closed_loop: bool = False) -> dict:
    tasks = [task for _, task in exp.tasks]
    specs = rf.stream_specs(exp.model.joint_names, [t.name for t in tasks],
                            [t.name for t in tasks if t.kind == "inequality"], [lv.name for lv in exp.levels],
                            scene.shape_names, scene.frame_names, scene.pair_names,
                            tracked=exp.model.actuated()[0] if closed_loop else ())
    if record_stacks:
        levels = build_levels(exp.levels, exp.model.nq)
        specs["stacks"] = rf.stacks_spec(exp.model.nq, [(lv.name, lv.rho, lv.m_eq, lv.m_in) for lv in levels])
    return specs


def series_columns(config: ExperimentConfig, closed_loop: bool = False) -> dict[str, list[str]]:
    """The columns of each series a run of ``config`` will write (builds the robot, runs nothing);
    ``closed_loop`` adds those of the commanded and measured joints, and their tracking error."""
    exp = build_experiment(config)
    try:
        specs = _streams(exp, build_scene(exp), False, closed_loop)
        out = {name: list(spec.columns) for name, spec in specs.items()}
        if closed_loop:
            out["tracking"] = out["measured"]
        return out
    finally:
        exp.close()


def run_experiment(config: ExperimentConfig, out_dir: str | Path | None = None, command: list[str] | None = None,
                   on_step: Callable[[StepInfo], None] | None = None, backend: str | None = None,
                   record_stacks: bool = False, cache: RunCache | None = None, store: str = "full",
                   feedback: Callable[[StepInfo], np.ndarray] | None = None, hil: dict | None = None) -> RunResult:
    """Run an experiment and write its run folder; returns even when the run fails.

    ``store``: ``full`` (the streams and their CSV copies) or ``series`` (the streams only: a
    sweep's default; ``hqpbench export RUN`` writes the CSVs later).
    ``record_stacks`` also stores every step's levels (A, b, C, d), for studying the solver
    on real stacks (``RunFolder.stacks``). ``cache`` shares the loaded robot and the compiled
    solver with earlier runs of this process (same results; see ``RunCache``).
    ``feedback`` closes the loop: called after ``on_step`` with the step's command, it returns
    q_k+1 as measured (hardware in the loop: ``LiveStream.feedback``); the run folder then also
    records the commanded and measured actuated joints (streams ``commanded``, ``measured``)
    and the manifest says how (``hil``).

    Steps reach the folder as they are computed (at most ``FLUSH_SECONDS`` late). Ctrl-C,
    SIGTERM and SIGHUP are recorded as status "interrupted" and re-raised (as
    ``RunInterrupted``, a KeyboardInterrupt) once the folder is whole; a failed solve or a full
    disk is recorded as "failed" and reported in the result.
    """
    exp = build_experiment(config, cache)
    try:
        solver_opts = dict(config.solver)
        if backend is not None:
            solver_opts.update(backend=backend, solver=None)
        try:
            if cache is not None:
                hqp = cache.solver(solver_opts["backend"], solver_opts["solver"], solver_opts["min_norm"])
            else:
                hqp = HierarchicalSolver(backend=solver_opts["backend"], solver=solver_opts["solver"],
                                         min_norm=solver_opts["min_norm"])
            # compile now (no solve), so that an unknown solver is refused before a folder exists
            hqp.backend_for(stack_shape(build_levels(exp.levels, exp.model.nq)))
        except SolverNotAvailableError as exc:
            raise InputFileError(config.path, "solver", str(exc)) from None
        scene = build_scene(exp)
        facts = rf.RunFacts(experiment=str(Path(config.path).resolve()), name=config.name, dt=config.dt,
                            steps_planned=config.steps, solver=solver_opts, joints=tuple(exp.model.joint_names),
                            tasks=_task_table(exp), plugins=tuple(_plugins(exp, solver_opts["backend"])),
                            actuated_joints=_actuated(exp.model), hil=hil)
        writer = rf.RunWriter.create(out_dir if out_dir is not None else config.output["dir"], config.name,
                                     software(command), facts, config.data,
                                     [f"{k}={v!r}" for k, v in config.overrides],
                                     _streams(exp, scene, record_stacks, feedback is not None), scene.record,
                                     store=store)
        log.info("run folder %s", writer.path)
        rec = _Recorder(exp, writer, scene, record_stacks)
        status, error, interrupt = "completed", None, None
        with interrupt_signals() as signals:
            try:
                _loop(exp, hqp, config, rec, on_step, signals.check, feedback)
            except LevelSolveError as exc:
                status, error = "failed", f"step {rec.done}: {exc}"
                if rec.failed is not None:
                    saved = writer.failed_step(stack_document(
                        rec.failed, solver_opts["min_norm"], f"step {rec.done} of {writer.path.name}: {exc}"))
                    if saved is not None:
                        error += f" (its stack: {saved.name}; hqpbench solve replays it)"
            except RunPruned as exc:  # a tuning stopped it: an outcome, not a failure
                status, error = "pruned", str(exc)
            except RunInterrupted as exc:
                status, error, interrupt = "interrupted", f"{exc.signal_name} at step {rec.done}", exc
            except KeyboardInterrupt as exc:
                status, error, interrupt = "interrupted", f"interrupted at step {rec.done}", exc
            except RunFolderError as exc:  # the disk is full: the folder keeps the steps on disk
                status, error = "failed", f"step {writer.steps}: {exc}"
            except HQPBenchError as exc:  # e.g. a CAN bus error in the step callback
                status, error, interrupt = "failed", f"step {rec.done}: {exc}", exc
            except Exception as exc:  # noqa: BLE001 - recorded in the folder, then re-raised
                status, error = "failed", f"step {rec.done}: {exc}\n{traceback.format_exc()}"
                interrupt = exc
            signals.hold()
            late = writer.finish(status, error, rf.summarize) or signals.noted
        if late is not None and interrupt is None:  # the run was whole: nothing left to stop
            log.info("%s received while the run folder was written; the run is %s", signal_name(late), status)
        if interrupt is not None:
            if isinstance(interrupt, KeyboardInterrupt):
                interrupt.folder = writer.path  # the CLI names it: where the computed steps are
            raise interrupt
        return RunResult(writer.path, writer.manifest["status"], writer.steps, writer.summary,
                         writer.manifest["error"])
    finally:
        exp.close()


def _loop(exp: Experiment, hqp: HierarchicalSolver, config: ExperimentConfig, rec: _Recorder, on_step,
          check_signals: Callable[[], None], feedback=None) -> None:
    model, dt = exp.model, config.dt
    t_kin = 0.0
    cols = slice(model.n_virtual, model.nq)  # the actuated joints: what drives command and measure
    flagged: set[str] = set()  # levels already warned of a set without interior
    for k in range(config.steps):
        with one_configuration(rec.tasks):  # the residuals and the rows at q_k: f(q), g(q) evaluated once
            residuals = rec.state()
            margins = rec.margins
            t0 = time.perf_counter()
            levels = build_levels(exp.levels, model.nq)
            t1 = time.perf_counter()
        try:
            sol = hqp.solve(levels)
            if not np.all(np.isfinite(sol.x)):
                raise LevelSolveError(len(levels) - 1, levels[-1].name, "non-finite velocity", hqp.solver_name or "")
        except LevelSolveError:
            rec.failed = levels  # saved in the run folder, for `hqpbench solve` to replay
            raise
        reports = sol.levels[: len(levels)]
        flat = _no_interior(levels, reports, k, flagged)  # timed with the solve: the cascade's own check
        t2 = time.perf_counter()
        q_next = model.q + dt * sol.x
        info = StepInfo(k, config.steps, residuals, sol.x, q_next, tuple(levels), margins)
        # the values of the command sent (not of each level's own optimum: a lower level may move it)
        row = (sol.x, levels, [lv.value(sol.x) for lv in levels], [float(r.fallback) for r in reports],
               (t_kin, t1 - t0, t2 - t1))
        if feedback is None:
            rec.step(*row, no_interior=flat)
            if on_step is not None:
                on_step(info)
        else:  # hardware in the loop: the next step starts where the joints are
            try:
                if on_step is not None:
                    on_step(info)  # the command goes out before the answers are awaited
                measured = np.asarray(feedback(info), dtype=float)
            except BaseException:  # the step was computed: kept, its measurement unknown
                rec.step(*row, {"commanded": q_next[cols], "measured": np.full(len(q_next[cols]), np.nan)},
                         no_interior=flat)
                raise
            rec.step(*row, {"commanded": q_next[cols], "measured": measured[cols]}, no_interior=flat)
            q_next = measured
        t3 = time.perf_counter()
        model.update(q_next, check_limits=False)
        t_kin = time.perf_counter() - t3
        check_signals()
    rec.state()


def _no_interior(levels, reports, step: int, flagged: set) -> list[int]:
    """1 for each level solved in a set without interior at this step (hqp.interior: about
    0.1 ms a step, an LP only where active rows are dependent); warned once per level."""
    found = sets_without_interior(levels, [r.optimum for r in reports])
    for k in found:
        if levels[k].name not in flagged:
            flagged.add(levels[k].name)
            log.warning("step %d: level %r was solved in a set without interior (at level %r's optimum, rows kept "
                        "from above hold with equality on the whole set), so its value moves with round-off; "
                        "rho > 0 on the task levels above it (eq. 49) avoids that", step, levels[k].name,
                        levels[k - 1].name)
    return [int(k in found) for k in range(len(levels))]


def _actuated(model) -> rf.ActuatedJoints:
    """Names and limits of the joints a robot really has (the free-flyer excluded), for CAN."""
    names, lower, upper, velocity = model.actuated()
    return rf.ActuatedJoints(tuple(names), model.n_virtual, np.asarray(lower, float), np.asarray(upper, float),
                             np.asarray(velocity, float))


def _task_table(exp: Experiment) -> tuple[rf.TaskRecord, ...]:
    from ..tasks.registry import task_types

    types = task_types()
    specs = [spec for level in exp.config.levels for spec in level.tasks]
    table = []
    for (level, task), spec in zip(exp.tasks, specs):
        rows = task.compute()
        info = types[spec.type]
        plugin = None if info.source == "hqpbench" else {"distribution": info.source, "version": info.version}
        table.append(rf.TaskRecord(level, task.name, type(task).__name__, spec.type, task.kind,
                                   int(rows.A.shape[0]), int(rows.C.shape[0]), plugin))
    return tuple(table)


def _plugins(exp: Experiment, backend: str) -> list[dict]:
    """The plugins a run used (task types and backend), with their versions, for the manifest."""
    from ..hqp.backends import backend_source
    from ..tasks.registry import task_types

    used = {}
    types = task_types()
    for level in exp.config.levels:
        for spec in level.tasks:
            info = types[spec.type]
            if info.source != "hqpbench":
                used[("hqpbench.tasks", spec.type)] = (info.source, info.version)
    source, version = backend_source(backend)
    if source != "hqpbench":
        used[("hqpbench.backends", backend)] = (source, version)
    return [{"group": g, "name": n, "distribution": d, "version": v} for (g, n), (d, v) in sorted(used.items())]
