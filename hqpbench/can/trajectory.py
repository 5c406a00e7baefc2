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
        actuated = run.manifest.get("actuated_joints")
        if not isinstance(actuated, dict):
            raise RunFolderError(f"{where}: no actuated_joints (made by an older hqpbench); rerun the experiment")
        try:
            k, names = int(actuated["first_column"]), [str(n) for n in actuated["names"]]
            limits = {key: np.array([np.nan if v is None else float(v) for v in actuated[key]])
                      for key in ("lower", "upper", "velocity")}
        except (KeyError, TypeError, ValueError):
            raise RunFolderError(f"{where}: actuated_joints needs first_column, names, lower, upper and velocity "
                                 "lists; the manifest is damaged") from None
        if not names or k < 0 or any(len(v) != len(names) for v in limits.values()):
            raise RunFolderError(f"{where}: actuated_joints lists {len(names)} names and limits of other lengths")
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
        fill = {"lower": -np.inf, "upper": np.inf, "velocity": np.inf}
        lower, upper, velocity = (np.where(np.isnan(limits[key]), fill[key], limits[key])
                                  for key in ("lower", "upper", "velocity"))
        return cls(names, run.dt, positions, velocities, lower, upper, velocity)
