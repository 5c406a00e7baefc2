"""The joint-command trajectory of a run folder (its documented format only)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import RunFolderError
from ..run_folder import RunFolder

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class JointTrajectory:
    """Command k is sent at step k: the position q_k+1 = q_k + qdot_k dt and the velocity qdot_k."""

    joints: list[str]
    dt: float  # [s] control period of the run
    positions: np.ndarray  # (steps, joints) [rad]
    velocities: np.ndarray  # (steps, joints) [rad/s]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray

    @property
    def steps(self) -> int:
        return len(self.positions)

    @classmethod
    def from_run(cls, path: str | Path, report: Callable[[str], None] | None = None) -> JointTrajectory:
        """The commands of a run folder, read through ``RunFolder``; a crashed run gives its
        complete steps (said through ``report``). Every value is checked finite here, so that no
        frame is ever built from a NaN or an infinity."""
        run = RunFolder.open(path)
        note = run.describe()
        if note is not None:
            (report or log.warning)(note)
        where = run.path / "manifest.json"
        actuated = run.record.actuated_joints  # checked by the run folder's own record
        k, names = actuated.first_column, list(actuated.names)
        q, qdot = run.q, run.qdot
        if k + len(names) > len(q.header) - 1:
            raise RunFolderError(f"{where}: actuated_joints columns {k}..{k + len(names) - 1} are beyond the "
                                 f"{len(q.header) - 1} columns of q")
        steps = min(len(qdot), len(q) - 1)
        if steps < 1:
            raise RunFolderError(f"{run.path}: the run has no solved step to stream")
        cols = slice(1 + k, 1 + k + len(names))
        positions, velocities = q.data[1:steps + 1, cols], qdot.data[:steps, cols]
        for label, values in (("q", positions), ("qdot", velocities)):
            if not np.all(np.isfinite(values)):
                raise RunFolderError(f"{run.path}: {label} holds non-finite values; nothing is streamed")
        lower, upper, velocity = actuated.lower, actuated.upper, actuated.velocity
        return cls(names, run.dt, positions, velocities, lower, upper, velocity)
