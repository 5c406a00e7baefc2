"""Quantities a run folder's streams give with its scene alone: the gaze angle, per state, and
a closed-loop run's tracking error, per step.

A gaze task's residual is ``||ov x op_t||`` [m^2] (the paper's eq. for the optical axis); a
person reads the angle between the optical axis and the target's direction [deg], computed
here from the recorded camera frame pose and the scene's gaze entry (camera frame, axis in it,
target).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np


def quaternion_matrix(quat) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = quat
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def gaze_angles(run, entry: dict | None = None) -> np.ndarray | None:
    """[deg] per state between the optical axis and the direction of the gaze target, for one
    gaze entry of scene.json (default the first); None when the run has no gaze task or no
    recorded camera frame."""
    scene = run.scene
    if scene is None or not scene.gaze:
        return None
    gaze = entry if entry is not None else scene.gaze[0]
    names, frames = run.poses("frames")
    if gaze["camera"] not in names:
        return None
    camera = frames[:, names.index(gaze["camera"])]
    target = np.asarray(gaze["target"], dtype=float)
    axis_local = np.asarray(gaze["axis"], dtype=float)
    out = np.empty(len(camera))
    for k, pose in enumerate(camera):
        axis = quaternion_matrix(pose[3:]) @ axis_local
        direction = target - pose[:3]
        cos = axis @ direction / (np.linalg.norm(axis) * np.linalg.norm(direction))
        out[k] = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return out


@dataclass(frozen=True)
class Tracking:
    """A closed-loop run's |measured - commanded| per step and actuated joint [rad or m]; nan
    where no measurement exists (the cycle at which the loop stopped)."""

    t: np.ndarray  # (steps,) [s]
    names: list[str]
    error: np.ndarray  # (steps, joints)

    def largest(self) -> np.ndarray:
        """Per step, the largest error over the joints (nan where none was measured)."""
        return _nanmax(self.error, axis=1)

    def peak(self) -> np.ndarray:
        """Per joint, its largest error over the run (nan where it was never measured)."""
        return _nanmax(self.error, axis=0)


def tracking(run) -> Tracking | None:
    """The tracking error of a closed-loop run (streams ``commanded`` and ``measured``); None
    for an open-loop run."""
    if "measured" not in run.streams:
        return None
    commanded, measured = run.series("commanded"), run.series("measured")
    return Tracking(measured.data[:, 0], list(measured.header[1:]),
                    np.abs(measured.data[:, 1:] - commanded.data[:, 1:]))


def _nanmax(values: np.ndarray, axis: int) -> np.ndarray:
    if not values.size:
        return np.full(values.shape[1 - axis], np.nan)
    with warnings.catch_warnings():  # an all-nan slice is a missing measurement, said by the nan
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmax(values, axis=axis)
