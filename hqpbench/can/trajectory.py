"""The joint-command trajectory of a run folder (its documented format only)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import RunFolderError
from ..run_folder import read_csv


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
    def from_run(cls, path: str | Path) -> JointTrajectory:
        path = Path(path)
        for name in ("manifest.json", "q.csv", "qdot.csv"):
            if not (path / name).is_file():
                raise RunFolderError(f"{path}: missing {name}; `hqpbench run EXPERIMENT.yaml` makes a run folder")
        manifest = json.loads((path / "manifest.json").read_text())
        actuated = manifest.get("actuated_joints")
        if actuated is None:
            raise RunFolderError(f"{path}: the manifest has no actuated_joints (made by an older hqpbench); "
                                 "rerun the experiment")
        k, names = actuated["first_column"], actuated["names"]
        _, q = read_csv(path / "q.csv")
        _, qdot = read_csv(path / "qdot.csv")
        steps = min(len(qdot), len(q) - 1)
        if steps < 1:
            raise RunFolderError(f"{path}: the run has no solved step to stream")
        cols = slice(1 + k, 1 + k + len(names))

        def limits(key, fill):
            return np.array([fill if v is None else v for v in actuated[key]], dtype=float)

        return cls(names, float(manifest["dt"]), q[1:steps + 1, cols], qdot[:steps, cols],
                   limits("lower", -np.inf), limits("upper", np.inf), limits("velocity", np.inf))
