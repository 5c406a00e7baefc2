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
from .solver import ACTIVE, FROZEN, implicit_equalities_eliminated, split_rank


def sets_without_interior(levels: Sequence[Level], optima: Sequence[np.ndarray]) -> list[int]:
    """Indices k >= 1 of the levels with rows of their own that were solved in a set without
    interior: the set Algorithm 1 builds from the optima of the levels above (their equalities,
    their frozen rows, their other rows kept at ``max(d, C x*)``) has implicit equalities at
    level k-1's optimum. A control step pays a matrix-vector product a level; the null space
    and the test only where two kept rows or more are active there."""
    n = levels[0].n
    fixed: list[np.ndarray] = []  # the rows held as equalities so far (levels' own, frozen)
    G_parts: list[np.ndarray] = []
    g_parts: list[np.ndarray] = []
    found = []
    for k, level in enumerate(levels):
        if k and (level.m_eq or level.m_in) and G_parts:
            x = np.asarray(optima[k - 1], dtype=float)
            G, g = np.vstack(G_parts), np.concatenate(g_parts)
            if np.count_nonzero(g - G @ x <= ACTIVE * np.maximum(1.0, np.abs(g))) >= 2:
                E = np.vstack(fixed) if fixed else np.zeros((0, n))
                Z = split_rank(E, float(np.linalg.norm(E)))[1] if E.shape[0] else np.eye(n)
                if Z.shape[1] and implicit_equalities_eliminated(x, Z, G, g)[0].shape[1] < Z.shape[1]:
                    found.append(k)
        x_k = np.asarray(optima[k], dtype=float)
        if level.m_eq:
            fixed.append(level.A)
        if level.m_in:
            Cx = level.C @ x_k
            frozen = Cx - level.d > FROZEN * np.maximum(1.0, np.abs(level.d))
            fixed.append(level.C[frozen])
            G_parts.append(level.C[~frozen])
            g_parts.append(np.maximum(level.d, Cx)[~frozen])
    return found


__all__ = ["sets_without_interior"]
