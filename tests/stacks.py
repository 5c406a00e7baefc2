"""Seeded random stacks with conflicting levels, dependent rows and infeasible inequalities."""

from __future__ import annotations

import numpy as np

from hqpbench.hqp import Level


def random_stack(seed: int, equality_only: bool = False, rho: float | None = None) -> list[Level]:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    p = int(rng.integers(1, 5))
    levels = []
    previous_rows = []
    for k in range(p):
        m_eq = int(rng.integers(0 if not equality_only else 1, 4))
        m_in = 0 if equality_only else int(rng.integers(0 if m_eq else 1, 6))
        A = rng.standard_normal((m_eq, n))
        C = rng.standard_normal((m_in, n))
        b = rng.standard_normal(m_eq)
        d = rng.standard_normal(m_in)
        # dependent rows: a combination of rows already in the stack
        if previous_rows and m_eq and rng.random() < 0.5:
            A[0] = rng.standard_normal(len(previous_rows)) @ np.array(previous_rows)
        if previous_rows and m_in and rng.random() < 0.5:
            C[0] = rng.standard_normal() * previous_rows[int(rng.integers(len(previous_rows)))]
        # an infeasible pair of inequalities: c x <= d0 and -c x <= -d0 - gap
        if m_in >= 2 and rng.random() < 0.5:
            C[1] = -C[0]
            d[1] = -d[0] - abs(rng.standard_normal()) - 0.1
        previous_rows += list(A) + list(C)
        r = rho if rho is not None else 0.0
        levels.append(Level(A=A, b=b, C=C, d=d, name=f"L{k}", rho=r))
    return levels
