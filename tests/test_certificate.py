"""The check the cascade applies to every fallback's answer."""

import numpy as np

from hqpbench.hqp.backends.base import LevelQP
from hqpbench.hqp.certificate import certify


def _box_qp():
    # minimise (z0 - 2)^2 + (z1 - 2)^2 over z0 <= 1: the optimum (1, 2), multiplier 2
    return LevelQP(A=np.eye(2), b=np.array([2.0, 2.0]), C=np.zeros((0, 2)), d=np.zeros(0),
                   G=np.array([[1.0, 0.0]]), g=np.array([1.0]), rho=0.0, q=np.zeros(2))


def test_the_optimum_passes_and_its_neighbours_fail():
    qp = _box_qp()
    assert certify(qp, np.array([1.0, 2.0])).ok
    assert not certify(qp, np.array([0.9, 2.0])).ok  # inside, not stationary
    off = certify(qp, np.array([1.001, 2.0]))  # stationary up to the row, but outside the set
    assert not off.ok and abs(off.infeasibility - 1e-3) < 1e-12


def test_an_exact_zero_residual_reads_optimal():
    qp = LevelQP(A=np.array([[1.0, 0.0]]), b=np.array([1.0]), C=np.zeros((0, 2)), d=np.zeros(0),
                 G=np.zeros((0, 2)), g=np.zeros(0), rho=0.0, q=np.zeros(2))
    assert certify(qp, np.array([1.0 + 1e-16, 7.0])).ok  # any z1: the level does not see it
