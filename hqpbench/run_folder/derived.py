"""Quantities a run folder's streams give with its scene alone: the gaze angle, per state.

A gaze task's residual is ``||ov x op_t||`` [m^2] (the paper's eq. for the optical axis); a
person reads the angle between the optical axis and the target's direction [deg], computed
here from the recorded camera frame pose and the scene's gaze entry (camera frame, axis in it,
target).
"""

from __future__ import annotations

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
