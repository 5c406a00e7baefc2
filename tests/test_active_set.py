"""The cascade's own primal active-set level solver, against an independent formulation."""

import numpy as np
import pytest

from hqpbench.hqp import active_set
from hqpbench.hqp.backends.base import LevelQP
from hqpbench.hqp.certificate import certify


def _level_qp(rng, p, m_eq, m_in, m_prior, rho):
    """A level QP as the cascade hands it down: z = 0 inside the prior set (room >= 0), some of
    its rows at z = 0 exactly (room 0), a singular Hessian when rho = 0 and m_eq < p."""
    G = rng.standard_normal((m_prior, p))
    g = np.abs(rng.standard_normal(m_prior))
    g[: m_prior // 3] = 0.0  # active at the anchor, as rows kept from the levels above are
    q = np.zeros(p) if rho == 0 else 2 * rho**2 * rng.standard_normal(p)
    return LevelQP(A=rng.standard_normal((m_eq, p)), b=5 * rng.standard_normal(m_eq),
                   C=rng.standard_normal((m_in, p)), d=rng.standard_normal(m_in), G=G, g=g, rho=rho, q=q)


def _cost(qp, z):
    return (np.sum((qp.A @ z - qp.b) ** 2) + np.sum(np.maximum(qp.C @ z - qp.d, 0.0) ** 2)
            + qp.rho**2 * z @ z + qp.q @ z)


def _clarabel(qp):
    import cvxpy as cp

    z = cp.Variable(qp.A.shape[1])
    cost = cp.sum_squares(qp.A @ z - qp.b) + cp.sum_squares(cp.pos(qp.C @ z - qp.d)) + qp.q @ z
    if qp.rho:
        cost = cost + qp.rho**2 * cp.sum_squares(z)
    cp.Problem(cp.Minimize(cost), [qp.G @ z <= qp.g]).solve(solver="CLARABEL")
    return np.asarray(z.value)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("rho", [0.0, 0.05])
def test_the_answer_is_optimal_and_no_worse_than_an_interior_point_solve(seed, rho):
    rng = np.random.default_rng(seed)
    p = int(rng.integers(4, 30))
    qp = _level_qp(rng, p, int(rng.integers(1, max(2, p // 4))), int(rng.integers(0, 6)),
                   int(rng.integers(p // 2, 3 * p)), rho)
    z, w, status = active_set.solve(qp)
    assert status == "optimal"
    assert np.all(qp.G @ z - qp.g <= 1e-9 * np.maximum(1.0, np.abs(qp.g)))  # inside the set, always
    np.testing.assert_allclose(w, np.maximum(qp.C @ z - qp.d, 0.0), atol=1e-9)
    assert certify(qp, z).ok
    reference = _clarabel(qp)
    assert _cost(qp, z) <= _cost(qp, reference) + 1e-7 * max(1.0, abs(_cost(qp, reference)))


def test_a_singular_hessian_with_active_rows_is_solved_exactly():
    """The shape of the user's humanoid hand level (28 variables, a rank-3 Hessian, rows active
    at the anchor), in closed form: minimise ||x_0..2 - t||^2 over x_0 <= 0, x_1 <= 0 gives
    x_0 = x_1 = 0, x_2 = t_2 and every other coordinate untouched (the least-norm answer)."""
    p = 28
    A = np.zeros((3, p))
    A[[0, 1, 2], [0, 1, 2]] = 1.0
    t = np.array([1.0, 2.0, 3.0])
    G = np.zeros((2, p))
    G[[0, 1], [0, 1]] = 1.0
    qp = LevelQP(A=A, b=t, C=np.zeros((0, p)), d=np.zeros(0), G=G, g=np.zeros(2), rho=0.0, q=np.zeros(p))
    z, _, status = active_set.solve(qp)
    expected = np.zeros(p)
    expected[2] = 3.0
    assert status == "optimal"
    np.testing.assert_allclose(z, expected, atol=1e-12)


def test_a_start_outside_the_set_is_refused_not_guessed():
    qp = LevelQP(A=np.eye(2), b=np.ones(2), C=np.zeros((0, 2)), d=np.zeros(0), G=np.eye(2), g=-np.ones(2), rho=0.0,
                 q=np.zeros(2))
    z, _, status = active_set.solve(qp)
    assert z is None and "start outside the set" in status
