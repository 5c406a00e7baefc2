"""Rotations as the robot layer uses them: quaternions (x, y, z, w, PyBullet's order), their
products, and the rotation vector of a matrix."""

from __future__ import annotations

import numpy as np


def quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k, 4) x (k, 4) Hamilton products of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a.T
    bx, by, bz, bw = b.T
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=1)


def matrix_to_quaternion(rot: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> unit quaternion (x, y, z, w), w >= 0 (Shepperd's method)."""
    m = np.asarray(rot, dtype=float)
    trace = np.trace(m)
    if trace > 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[i], q[j], q[k] = 0.25 * s, (m[j, i] + m[i, j]) / s, (m[k, i] + m[i, k]) / s
        q[3] = (m[k, j] - m[j, k]) / s
    q = np.array(q)
    return q if q[3] >= 0 else -q


def rotation_vector(rot: np.ndarray) -> np.ndarray:
    """The rotation vector (axis times angle in [0, pi]) of a rotation matrix, through its unit
    quaternion, which stays well conditioned near 0 and near pi."""
    x, y, z, w = matrix_to_quaternion(rot)
    s = np.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return 2.0 * np.array([x, y, z])  # first order: angle ~ 2 s
    return (2.0 * np.arctan2(s, w) / s) * np.array([x, y, z])
