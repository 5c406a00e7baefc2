"""Closed-form and brute-force distances between segments, points and planes: the independent
reference for the closest-point tests."""

import numpy as np
from scipy.optimize import minimize


def segment_point(p0, p1, x):
    """Distance from point x to segment [p0, p1] (closed form)."""
    p0, p1, x = map(np.asarray, (p0, p1, x))
    t = np.clip(np.dot(x - p0, p1 - p0) / np.dot(p1 - p0, p1 - p0), 0.0, 1.0)
    return float(np.linalg.norm(p0 + t * (p1 - p0) - x))


def segment_segment(p0, p1, q0, q1):
    """Distance between two segments: dense grid over (s, t), then a bounded local refinement."""
    p0, p1, q0, q1 = map(np.asarray, (p0, p1, q0, q1))
    s = np.linspace(0, 1, 401)
    a = p0 + s[:, None] * (p1 - p0)
    b = q0 + s[:, None] * (q1 - q0)
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    i, j = np.unravel_index(np.argmin(d), d.shape)

    def dist(v):
        return np.linalg.norm(p0 + v[0] * (p1 - p0) - q0 - v[1] * (q1 - q0))

    res = minimize(dist, [s[i], s[j]], bounds=[(0, 1), (0, 1)], method="L-BFGS-B", options={"ftol": 1e-15})
    return float(min(res.fun, d[i, j]))
