"""Shared helpers for the robot tests: random configurations and finite differences."""

import numpy as np
from scipy.spatial.transform import Rotation

FD_STEP = 1e-3  # PyBullet link states are float32: smaller steps drown in rounding
FD_ANGULAR_STEP = 2e-3  # float32 quaternions: rotation noise ~2e-7 rad, so a larger step
FD_TOL = 3e-4  # measured worst cases: points 7e-5, angular 1e-4, CoM 1e-5, distance rows 4e-6


def random_configuration(model, rng, margin=0.05):
    span = np.where(np.isfinite(model.upper - model.lower), model.upper - model.lower, 2.0)
    margin = np.minimum(margin, 0.1 * span)  # e.g. the Panda's 4 cm finger joints
    lo = np.where(np.isfinite(model.lower), model.lower + margin, -1.0)
    hi = np.where(np.isfinite(model.upper), model.upper - margin, 1.0)
    q = rng.uniform(lo, hi)
    if model.n_virtual:
        q[:3] = rng.uniform(-0.5, 0.5, 3)  # base position [m]
        q[3:6] = rng.uniform(-1.0, 1.0, 3)  # base yaw, pitch, roll, away from pitch = +-pi/2
    return q


def _central(model, q, value, difference, step):
    cols = []
    for i in range(model.nq):
        dq = np.zeros(model.nq)
        dq[i] = step
        model.update(q + dq, check_limits=False)
        plus = value()
        model.update(q - dq, check_limits=False)
        cols.append(difference(plus, value()) / (2 * step))
    model.update(q, check_limits=False)
    return np.stack(cols, axis=-1)


def fd_jacobian(model, q, value, step=FD_STEP):
    """Central differences of value() (an array) over the configuration; leaves model at q."""
    return _central(model, q, lambda: np.array(value(), dtype=float), np.subtract, step)


def fd_angular_jacobian(model, q, rotation, step=FD_ANGULAR_STEP):
    """Central differences of a world rotation: omega = log(R(q+h) R(q-h)^T) / 2h."""
    return _central(model, q, rotation, lambda plus, minus: Rotation.from_matrix(plus @ minus.T).as_rotvec(), step)
