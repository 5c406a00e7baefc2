"""Sets without interior: where a level's value moves with any solver's tolerance.

A level whose optimum presses on several kept inequality rows at once, rows that are
positively dependent there, hands down a set of lower dimension than its equalities say: the
set has no interior. The cascade still solves the level below exactly in it (implicit
equalities, docs/cascade.md), but on such a set the value of the level below depends steeply
on the bounds, so round-off of the size of a BLAS kernel's changes it (measured on the KUKA
sphere at rho = 0: step 1's posture value 6.79 against 6.22 between two OpenBLAS kernels).
``rho > 0`` on the level above (eq. 49) is the remedy.

This is found after a solve, from the levels' optima, so it reads any backend's answer.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .level import Level
from .solver import FROZEN, implicit_equalities_eliminated, split_rank


def sets_without_interior(levels: Sequence[Level], optima: Sequence[np.ndarray]) -> list[int]:
    """Indices k >= 1 of the levels with rows of their own that were solved in a set without
    interior: the set Algorithm 1 builds from the optima of the levels above (their equalities,
    their frozen rows, their other rows kept at ``max(d, C x*)``) has implicit equalities at
    level k-1's optimum."""
    n = levels[0].n
    Z = np.eye(n)
    G, g = np.zeros((0, n)), np.zeros(0)
    found = []
    for k, level in enumerate(levels):
        x = np.asarray(optima[k - 1], dtype=float) if k else np.zeros(n)
        if k and (level.m_eq or level.m_in) and Z.shape[1] and G.shape[0] >= 2:
            if implicit_equalities_eliminated(x, Z, G, g)[0].shape[1] < Z.shape[1]:
                found.append(k)
        x_k = np.asarray(optima[k], dtype=float)
        fixed = [level.A] if level.m_eq else []
        if level.m_in:
            Cx = level.C @ x_k
            frozen = Cx - level.d > FROZEN * np.maximum(1.0, np.abs(level.d))
            fixed.append(level.C[frozen])
            G = np.vstack([G, level.C[~frozen]])
            g = np.concatenate([g, np.maximum(level.d, Cx)[~frozen]])
        for rows in fixed:
            if rows.shape[0] and Z.shape[1]:
                Z = Z @ split_rank(rows @ Z, float(np.linalg.norm(rows)))[1]
    return found


__all__ = ["sets_without_interior"]
