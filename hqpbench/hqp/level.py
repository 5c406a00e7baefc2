"""A priority level: equality rows ``A x = b`` and inequality rows ``C x <= d``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidStackError

# |entry| of A, b, C, d above this is refused: with n ~ 34 variables, a row's round-off in double
# precision (2.2e-16 x 1e6 x n ~ 1e-8) would reach the solvers' primal tolerance (1e-7), so the
# level's optimum and the set kept below it would no longer mean anything. Scale such rows.
MAX_ENTRY = 1e6
MAX_RHO = 1e3  # rho^2 = 1e6 already outweighs any task row within MAX_ENTRY



def _as_matrix(value, n: int | None, what: str, level: str) -> np.ndarray:
    if value is None:
        return np.zeros((0, n if n is not None else 0))
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidStackError(f"level {level!r}: {what} is not numeric ({exc})") from None
    if arr.size == 0 and arr.ndim <= 2:
        return np.zeros((0, n if n is not None else (arr.shape[-1] if arr.ndim == 2 else 0)))
    if arr.ndim != 2:
        hint = f": write one row as [[...]], shape (1, {arr.shape[0]})" if arr.ndim == 1 else ""
        raise InvalidStackError(f"level {level!r}: {what} must be a 2-D matrix (rows, n), got shape {arr.shape}{hint}")
    return arr


def _as_vector(value, what: str, level: str) -> np.ndarray:
    if value is None:
        return np.zeros(0)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidStackError(f"level {level!r}: {what} is not numeric ({exc})") from None
    if arr.ndim != 1 and arr.size:
        raise InvalidStackError(f"level {level!r}: {what} must be a vector of shape (rows,), got shape {arr.shape}")
    return arr.reshape(-1)


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Level:
    """One level of the hierarchy (eq. 49-50 of Kanoun et al. 2011).

    The level minimises ``||A x - b||^2 + ||w||^2 + rho^2 ||x||^2`` subject to
    ``C x - w <= d``, ``w >= 0``, inside the optimal set of every level above.

    Attributes:
        A: Equality rows, shape (m_eq, n); may have zero rows.
        b: Equality targets, shape (m_eq,).
        C: Inequality rows, shape (m_in, n), meaning ``C x <= d``; may have zero rows.
        d: Inequality bounds, shape (m_in,).
        name: Label used in reports and error messages.
        rho: Regularisation weight rho of eq. (49); the cost term is rho^2 ||x||^2.

    Arrays are copied on the way in and stored read-only.
    """

    # given as anything array-like (or None: no rows); stored as read-only float arrays
    A: np.ndarray = None  # type: ignore[assignment]
    b: np.ndarray = None  # type: ignore[assignment]
    C: np.ndarray = None  # type: ignore[assignment]
    d: np.ndarray = None  # type: ignore[assignment]
    name: str = "level"
    rho: float = 0.0

    def __post_init__(self) -> None:
        name = str(self.name)
        A = _as_matrix(self.A, None, "A", name)
        C = _as_matrix(self.C, None, "C", name)
        n_candidates = {m.shape[1] for m in (A, C) if m.shape[0] > 0}
        if len(n_candidates) > 1:
            raise InvalidStackError(
                f"level {name!r}: A has {A.shape[1]} columns but C has {C.shape[1]}; "
                "both must have one column per variable"
            )
        n = n_candidates.pop() if n_candidates else max(A.shape[1], C.shape[1])
        A = A.reshape(A.shape[0], n) if A.shape[0] == 0 else A
        C = C.reshape(C.shape[0], n) if C.shape[0] == 0 else C
        b = _as_vector(self.b, "b", name)
        d = _as_vector(self.d, "d", name)
        if b.shape[0] != A.shape[0]:
            raise InvalidStackError(
                f"level {name!r}: A has {A.shape[0]} rows but b has {b.shape[0]} entries"
            )
        if d.shape[0] != C.shape[0]:
            raise InvalidStackError(
                f"level {name!r}: C has {C.shape[0]} rows but d has {d.shape[0]} entries"
            )
        for key, arr in (("A", A), ("b", b), ("C", C), ("d", d)):
            if not np.abs(arr).max(initial=0.0) <= MAX_ENTRY:  # also false for NaN
                if not np.all(np.isfinite(arr)):
                    bad = np.argwhere(~np.isfinite(arr))[0].tolist()
                    raise InvalidStackError(
                        f"level {name!r}: {key}{bad} is {arr[tuple(bad)]}; every entry must be finite"
                    )
                bad = np.argwhere(np.abs(arr) > MAX_ENTRY)[0].tolist()
                raise InvalidStackError(
                    f"level {name!r}: {key}{bad} is {arr[tuple(bad)]:g}; entries beyond +-{MAX_ENTRY:g} make the "
                    "QP meaningless in double precision: scale the rows"
                )
        try:
            rho = float(self.rho)
        except (TypeError, ValueError, OverflowError):
            raise InvalidStackError(f"level {name!r}: rho={str(self.rho)[:40]} is not a number") from None
        if not 0 <= rho <= MAX_RHO:
            raise InvalidStackError(f"level {name!r}: rho={rho:g} must be in [0, {MAX_RHO:g}]")
        for key, arr in (("A", A), ("b", b), ("C", C), ("d", d)):
            object.__setattr__(self, key, _frozen(np.ascontiguousarray(arr)))
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "rho", rho)

    @property
    def n(self) -> int:
        """Number of variables the rows act on (0 for a level with no rows)."""
        return self.A.shape[1]

    @property
    def m_eq(self) -> int:
        return self.A.shape[0]

    @property
    def m_in(self) -> int:
        return self.C.shape[0]

    def value(self, x: np.ndarray) -> float:
        """The level's task cost ``||A x - b||^2 + ||max(0, C x - d)||^2`` at x."""
        r = self.A @ x - self.b
        v = np.maximum(0.0, self.C @ x - self.d)
        return float(r @ r + v @ v)

    def widened(self, n: int) -> Level:
        """This level with its empty parts given n columns (no-op when already n wide)."""
        if self.n == n:
            return self
        return Level(
            A=np.zeros((0, n)) if self.m_eq == 0 else self.A,
            b=self.b,
            C=np.zeros((0, n)) if self.m_in == 0 else self.C,
            d=self.d,
            name=self.name,
            rho=self.rho,
        )
