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
}


@pytest.fixture(autouse=True)
def _quiet_solvers():
    # cvxpy warns "Solution may be inaccurate" before hqpbench logs and handles it
    logging.getLogger("hqpbench").setLevel(logging.ERROR)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Solution may be inaccurate")
        yield
