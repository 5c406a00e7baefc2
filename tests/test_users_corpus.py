"""Users' robots: every pybullet_data URDF with six movable joints or more, with the stack a
new user writes (hqpbench.benchmark.users), at rho = 0 and 0.01, 200 steps, every backend.

What a user relies on, checked from the run folder and the recorded stacks:
- no run fails;
- at every step the command sent meets the constraints level's rows (recomputed here from the
  recorded rows and qdot). Tolerance: each of the five solves of a step (four levels, the
  min-norm step) may leave the set handed down by 1e-9 (relative, solver.HELD), so 5e-9;
- every 10th step's levels, solved again by the backend, meet the sets handed down and pass
  their optimality certificate there (bench.reference.kkt_gaps, written apart from the
  cascade), or, where the certificate's threshold-built sets cannot decide, a value no worse
  than a second formulation's (the cvxpy backend's for direct and compiled, direct's for cvxpy);
- rho = 0.01: every 10th step's command equals the second formulation's answer on the same
  stack, within 1e-6 (relative) for direct and compiled, 1e-3 for the cvxpy backend (its own
  inaccuracy, below). Whole runs of different backends part
  ways over 200 steps even at rho = 0.01 (measured: 2.0 rad/s apart by step 92 on a KUKA),
  because a constraint that becomes active one step earlier changes the rest of the run.
"""

import logging

import numpy as np
import pytest

from hqpbench.bench.reference import kkt_gaps
from hqpbench.benchmark.users import URDFS, discover, write_experiment
from hqpbench.experiment import load_experiment, run_experiment
from hqpbench.hqp import HierarchicalSolver, Level
from hqpbench.hqp.interior import sets_without_interior
from hqpbench.run_folder import RunFolder

BACKENDS = ("direct", "compiled", "cvxpy")
ROWS_HELD = 5e-9
# 1e-6; above it (the racecar's wheel moves its frame through a Jacobian entry of 3e-8, PyBullet's
# float32 round-off 2^-25, whose gradient of 1e-8 leaves a residual of 8e-14 that reads 1.3e-5),
# the level's value must equal the second formulation's
STATIONARY = 1e-6
# the cvxpy backend's DAQP runs on cvxpy's canonical form with a proximal weight of 1e-4, which
# leaves it about 1e-5 from the optimum (tests/test_users_robots.py), and up to 2.6e-4 on a value
# at rho = 0 below a nearly degenerate level (the humanoid's posture, step 180: measured)
AGREE = {"direct": 1e-6, "compiled": 1e-6, "cvxpy": 1e-3}
EVERY = 10


def test_the_corpus_is_every_urdf_of_pybullet_data_with_six_joints_or_more():
    assert discover() == list(URDFS)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("users")


def _levels(entries):
    return [Level(A=e["A"], b=e["b"], C=e["C"], d=e["d"], rho=e["rho"], name=e["name"]) for e in entries]


@pytest.mark.parametrize("rho", [0.0, 0.01])
@pytest.mark.parametrize("urdf", URDFS)
def test_a_users_robot_runs_and_keeps_its_constraints(folder, urdf, rho):
    runs = {}
    logging.disable(logging.WARNING)  # the runs' warnings (sets without interior) are expected here
    try:
        for backend in BACKENDS:
            path = write_experiment(urdf, folder / urdf.replace("/", "_"), rho=rho, backend=backend)
            result = run_experiment(load_experiment(path), out_dir=folder / "runs", record_stacks=True)
            assert result.status == "completed", (backend, result.error)
            runs[backend] = RunFolder.open(result.path)
    finally:
        logging.disable(logging.NOTSET)
    for backend, run in runs.items():
        n, stacks = run.stacks()
        qdot = run.qdot.data[:, 1:]
        assert len(stacks) == 200
        for k, entries in enumerate(stacks):
            constraints = entries[0]  # recomputed from the recorded rows and the command sent
            broken = (constraints["C"] @ qdot[k] - constraints["d"]) / np.maximum(1.0, np.abs(constraints["d"]))
            assert broken.max() <= ROWS_HELD, (backend, k, broken.max())
        for k in range(0, 200, EVERY):
            levels = _levels(stacks[k])
            sol = HierarchicalSolver(backend=backend).solve(levels)
            other = HierarchicalSolver(backend="cvxpy" if backend != "cvxpy" else "direct").solve(levels)
            feasible = 1e-4 if backend == "cvxpy" else 1e-8  # cvxpy's DAQP: eps_prox 1e-4 (test_users_robots.py)
            flat = sets_without_interior(levels, [r.optimum for r in sol.levels])
            for i, ((stationarity, infeasibility), report, second) in enumerate(zip(
                    kkt_gaps(levels, [r.optimum for r in sol.levels]), sol.levels, other.levels)):
                if report.solver == "none":
                    continue  # no free direction left: the levels above fixed the point, nothing to choose
                assert infeasibility <= feasible, (backend, k, report.name, infeasibility)
                if stationarity > STATIONARY and i not in flat:
                    # where the certificate's threshold-built sets cannot decide, the level's value,
                    # in its set, is no worse than the second formulation's. In a set without
                    # interior neither decides (the certificate can miss its implicit equalities;
                    # a value moves with any tolerance: a humanoid's posture level read 91.2 with
                    # direct and 82.2 with cvxpy, whose set is 1e-5 looser): not judged there
                    assert report.value <= second.value + AGREE[backend] * max(1.0, abs(second.value)), (
                        backend, k, report.name, stationarity, report.value, second.value)
            if rho > 0:  # one optimum per level: the command sent is that one, whoever computed it
                error = np.abs(qdot[k] - other.x) / np.maximum(1.0, np.abs(other.x))
                assert error.max() <= AGREE[backend], (backend, k, error.max())
