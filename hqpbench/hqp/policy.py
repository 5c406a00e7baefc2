"""The solver policy both backends share: which QP solver first, which ones after it, and the
settings each runs with. Written once here; each backend only maps the names onto its API.

Measured on the test stacks and the stack corpus (README, "Choice of solver"): DAQP, an active-set
solver, takes 0.05-0.3 ms per level QP where Clarabel's interior point takes 2-4 ms, and with
these settings it meets the hierarchy to 1e-6 relative; Clarabel, then OSQP, take over when it
does not, and every fallback is counted and reported.
"""

from __future__ import annotations

from ..exceptions import SolverNotAvailableError

DEFAULT_SOLVER = "daqp"
#: tried in order when the primary solver fails, whichever it is (the primary itself and solvers
#: not installed skipped), unless the user names the fallbacks (None: none)
DEFAULT_CHAIN = ("daqp", "clarabel", "osqp")
#: settings by solver (lower-case names); a user's settings go to the primary solver only
SETTINGS: dict[str, dict] = {
    # primal_tol 1e-7: no failure on the test stacks (1e-9: 4, 1e-10: 11 "infeasible");
    # eta_prox 1e-12 iterates the proximal point of a singular Hessian (rho = 0) to convergence
    "daqp": {"primal_tol": 1e-7, "eta_prox": 1e-12},
    "clarabel": {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "max_iter": 200000,
             "eps_prim_inf": 1e-12, "eps_dual_inf": 1e-12},
}


def fallbacks(primary: str, option, valid) -> tuple[str, ...]:
    """The fallback chain for ``primary``: the user's option (a name, a list, or None for none)
    or DEFAULT_CHAIN without the primary; every name the user gives must be one of ``valid``
    (lower-case), the default's are kept when installed."""
    if option == "default":
        return tuple(name for name in DEFAULT_CHAIN if name != primary and name in valid)
    chain = option
    if chain is None:
        chain = ()
    elif isinstance(chain, str):
        chain = (chain,)
    chain = tuple(name.lower() for name in chain if name.lower() != primary)
    for name in chain:
        if name not in valid:
            raise SolverNotAvailableError(f"fallback solver {name.upper()!r} is not installed; installed: "
                                          f"{', '.join(sorted(s.upper() for s in valid))}")
    return chain


def settings_for(name: str, primary: str, user: dict, base: dict | None = None,
                 formulation: dict | None = None) -> dict:
    """The settings a solver runs with: the policy's (or ``base`` for a solver beyond it), then
    what a backend's formulation needs, then the user's for the primary."""
    return {**SETTINGS.get(name, base or {}), **(formulation or {}), **(user if name == primary else {})}
