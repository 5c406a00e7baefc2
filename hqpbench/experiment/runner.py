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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import run_folder as rf
from ..exceptions import HQPBenchError, InputFileError, LevelSolveError, SolverNotAvailableError
from ..hqp import HierarchicalSolver
from ..hqp.stack import stack_shape
from ..tasks import build_levels
from .builder import Experiment, build_experiment
from .config import ExperimentConfig
from .manifest import base_manifest, now

log = logging.getLogger(__name__)
SATURATION_TOL = 1e-6  # an inequality row counts as saturated when C qdot >= d - tol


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


class _Rows:
    """Rows of one series, grown by doubling: memory follows the steps computed, not planned."""

    def __init__(self, width: int, capacity: int):
        self.data = np.full((max(1, capacity), width), np.nan)

    def __setitem__(self, k: int, row) -> None:
        if k >= len(self.data):
            grown = np.full((max(2 * len(self.data), k + 1), self.data.shape[1]), np.nan)
            grown[: len(self.data)] = self.data
            self.data = grown
        self.data[k] = row

    def __getitem__(self, index):
        return self.data[index]

    def filled(self, k: int) -> bool:
        return k < len(self.data) and not np.isnan(self.data[k]).any()


class _Recorder:
    def __init__(self, exp: Experiment, steps: int):
        self.exp = exp
        self.names = [task.name for _, task in exp.tasks]
        self.level_names = [level.name for level in exp.levels]
        n, nq, nt, nl = min(steps, 4096), exp.model.nq, len(self.names), len(exp.levels)
        self.q = _Rows(nq, n + 1)
        self.qdot = _Rows(nq, n)
        self.residual = _Rows(nt, n + 1)
        self.value = _Rows(nl, n)
        self.saturated = _Rows(nl, n)
        self.timing = _Rows(4, n)
        self.done = 0  # solved steps

    def state(self, k: int) -> dict[str, float]:
        self.q[k] = self.exp.model.q
        self.residual[k] = [task.residual() for _, task in self.exp.tasks]
        return dict(zip(self.names, self.residual[k]))


def _saturated(levels, x) -> list[int]:
    return [int(np.count_nonzero(lv.C @ x >= lv.d - SATURATION_TOL)) for lv in levels]


def run_experiment(config: ExperimentConfig, out_dir: str | Path | None = None, command: list[str] | None = None,
                   on_step: Callable[[StepInfo], None] | None = None, backend: str | None = None) -> RunResult:
    """Run an experiment and write its run folder; returns even when the run fails.

    KeyboardInterrupt is recorded as status "interrupted" and re-raised after the folder is
    written; a failed solve is recorded as "failed" and reported in the result.
    """
    exp = build_experiment(config)
    try:
        solver_opts = dict(config.solver)
        if backend is not None:
            solver_opts.update(backend=backend, solver=None)
        try:
            hqp = HierarchicalSolver(backend=solver_opts["backend"], solver=solver_opts["solver"],
                                     min_norm=solver_opts["min_norm"])
            # compile now (no solve), so that an unknown solver is refused before a folder exists
            hqp.backend_for(stack_shape(build_levels(exp.levels, exp.model.nq)))
        except SolverNotAvailableError as exc:
            raise InputFileError(config.path, "solver", str(exc)) from None
        path = rf.new_run_dir(out_dir if out_dir is not None else config.output["dir"], config.name)
        manifest = base_manifest(command)
        manifest.update(experiment=str(Path(config.path).resolve()), name=config.name, dt=config.dt,
                        steps_planned=config.steps, steps_completed=0, solver=solver_opts,
                        joints=list(exp.model.joint_names), tasks=_task_table(exp),
                        actuated_joints=_actuated(exp.model))
        rf.write_yaml(path / "config.yaml", config.data)
        rf.write_yaml(path / "overrides.yaml", [f"{k}={v!r}" for k, v in config.overrides])
        rf.write_json(path / "manifest.json", manifest)
        log.info("run folder %s", path)
        rec = _Recorder(exp, config.steps)
        status, error, interrupt = "completed", None, None
        try:
            _loop(exp, hqp, config, rec, on_step)
        except LevelSolveError as exc:
            status, error = "failed", f"step {rec.done}: {exc}"
        except KeyboardInterrupt as exc:
            status, error, interrupt = "interrupted", f"interrupted at step {rec.done}", exc
        except HQPBenchError as exc:  # e.g. a CAN bus error in the step callback
            status, error, interrupt = "failed", f"step {rec.done}: {exc}", exc
        except Exception as exc:  # noqa: BLE001 - recorded in the folder, then re-raised
            status, error = "failed", f"step {rec.done}: {exc}\n{traceback.format_exc()}"
            interrupt = exc
        summary = _write_series(path, exp, config, rec, status)
        manifest.update(ended=now(), status=status, error=error, steps_completed=rec.done)
        rf.write_json(path / "manifest.json", manifest)
        if interrupt is not None:
            raise interrupt
        return RunResult(path, status, rec.done, summary, error)
    finally:
        exp.close()


def _loop(exp: Experiment, hqp: HierarchicalSolver, config: ExperimentConfig, rec: _Recorder, on_step) -> None:
    model, dt = exp.model, config.dt
    t_kin = 0.0
    for k in range(config.steps):
        residuals = rec.state(k)
        t0 = time.perf_counter()
        levels = build_levels(exp.levels, model.nq)
        t1 = time.perf_counter()
        sol = hqp.solve(levels)
        t2 = time.perf_counter()
        if not np.all(np.isfinite(sol.x)):
            raise LevelSolveError(len(levels) - 1, levels[-1].name, "non-finite velocity", hqp.solver_name or "")
        rec.qdot[k] = sol.x
        rec.value[k] = [lv.value for lv in sol.levels[: len(levels)]]
        rec.saturated[k] = _saturated(levels, sol.x)
        t3 = time.perf_counter()
        model.update(model.q + dt * sol.x, check_limits=False)
        t_next = time.perf_counter() - t3
        rec.timing[k] = (t_kin, t1 - t0, t2 - t1, t_kin + (t2 - t0))
        t_kin = t_next
        rec.done = k + 1
        if on_step is not None:
            on_step(StepInfo(k, config.steps, residuals, rec.qdot[k], model.q))
    rec.state(config.steps)


def _actuated(model) -> dict:
    """Names and limits of the joints a robot really has (the free-flyer excluded), for CAN."""
    names, lower, upper, velocity = model.actuated()

    def finite(values):
        return [float(v) if np.isfinite(v) else None for v in values]

    return {"names": names, "first_column": model.n_virtual, "lower": finite(lower), "upper": finite(upper),
            "velocity": finite(velocity)}


def _task_table(exp: Experiment) -> list[dict]:
    table = []
    for level, task in exp.tasks:
        rows = task.compute()
        table.append({"level": level, "task": task.name, "type": type(task).__name__, "kind": task.kind,
                      "equality_rows": int(rows.A.shape[0]), "inequality_rows": int(rows.C.shape[0])})
    return table


def _write_series(path: Path, exp: Experiment, config: ExperimentConfig, rec: _Recorder, status: str) -> dict:
    n = rec.done
    q_rows = n + 1 if rec.residual.filled(n) else n  # the final state, when reached
    t_q = np.arange(q_rows) * config.dt
    t = np.arange(n) * config.dt
    joints = list(exp.model.joint_names)
    rf.write_csv(path / "q.csv", ["t"] + joints, np.c_[t_q, rec.q[:q_rows]])
    rf.write_csv(path / "qdot.csv", ["t"] + joints, np.c_[t, rec.qdot[:n]])
    rf.write_csv(path / "tasks.csv", ["t"] + rec.names, np.c_[t_q, rec.residual[:q_rows]])
    rf.write_csv(path / "levels.csv",
                 ["t"] + [f"value:{name}" for name in rec.level_names]
                 + [f"saturated:{name}" for name in rec.level_names] + ["saturated:total"],
                 np.c_[t, rec.value[:n], rec.saturated[:n], rec.saturated[:n].sum(axis=1)])
    rf.write_csv(path / "timing.csv", ["step", "kinematics", "build", "solve", "total"],
                 np.c_[np.arange(n), rec.timing[:n]])
    rf.write_npz(path / "series.npz", {
        "t": t, "t_q": t_q, "q": rec.q[:q_rows], "qdot": rec.qdot[:n], "residual": rec.residual[:q_rows],
        "level_value": rec.value[:n], "saturated": rec.saturated[:n], "joint_names": np.array(joints),
        "task_names": np.array(rec.names), "level_names": np.array(rec.level_names),
    })
    summary = _summary(rec, config, status, q_rows)
    rf.write_json(path / "summary.json", summary)
    return summary


def _summary(rec: _Recorder, config: ExperimentConfig, status: str, q_rows: int) -> dict:
    n = rec.done
    res = rec.residual[:q_rows]
    timing = rec.timing[:n]
    out = {
        "status": status,
        "steps_completed": n,
        "duration": n * config.dt,
        "tasks": {
            name: {"initial": float(res[0, i]), "final": float(res[-1, i]), "max": float(np.max(res[:, i]))}
            for i, name in enumerate(rec.names)
        } if q_rows else {},
        "timing_ms": {
            part: {"median": float(np.median(timing[:, j]) * 1e3), "p95": float(np.percentile(timing[:, j], 95) * 1e3)}
            for j, part in enumerate(("kinematics", "build", "solve", "total"))
        } if n else {},
    }
    return out
