import logging
import sys
import warnings
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

#: Every (backend, solver) the tests run, with the tolerances it honestly reaches
#: (measured: hqpbench bench accuracy, docs/cascade.md "Choice of solver"): (relative tolerance on level values of the
#: seeded random stacks, absolute tolerance on x in the hand-worked cases).
CONFIGS = {
    ("cvxpy", "CLARABEL"): (1e-6, 1e-5),
    ("cvxpy", "DAQP"): (1e-6, 1e-5),
    ("direct", "daqp"): (1e-6, 1e-5),
    ("compiled", "daqp"): (1e-6, 1e-5),
}


@pytest.fixture(params=["python", "compiled"])
def both_cores(request, monkeypatch):
    """Runs a test of the direct backend twice: as written, and with the name "direct" served by
    the compiled backend (the compiled core, and the Python cascade where it declines), so that
    every direct-backend test holds both (``pytestmark = pytest.mark.usefixtures("both_cores")``)."""
    if request.param == "compiled":
        from hqpbench.hqp import solver as solver_module
        from hqpbench.hqp.backends.compiled_backend import CompiledBackend

        class CompiledAsDirect(CompiledBackend):
            name = "direct"

        real = solver_module.get_backend_class
        monkeypatch.setattr(solver_module, "get_backend_class",
                            lambda name: CompiledAsDirect if name == "direct" else real(name))
    return request.param


@pytest.fixture(autouse=True)
def _quiet_solvers():
    # cvxpy warns "Solution may be inaccurate" before hqpbench logs and handles it
    logging.getLogger("hqpbench").setLevel(logging.ERROR)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Solution may be inaccurate")
        yield


def pytest_collection_modifyitems(config, items):
    """both_cores' "compiled" run of a test whose backend is cvxpy (or the compiled backend
    itself) repeats its "python" run exactly: left out (1018 tests; the cvxpy ones took 33 s on 2 workers)."""
    kept, dropped = [], []
    for item in items:
        callspec = getattr(item, "callspec", None)
        if callspec is not None and callspec.params.get("both_cores") == "compiled":
            names = {v if isinstance(v, str) else v[0] for k, v in callspec.params.items()
                     if k != "both_cores" and isinstance(v, (str, tuple)) and v}
            if names & {"cvxpy", "compiled"}:
                dropped.append(item)
                continue
        kept.append(item)
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = kept
