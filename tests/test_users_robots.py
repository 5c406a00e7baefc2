"""The hierarchy on a robot a user brings: the DeepMimic humanoid of pybullet_data through
``hqpbench describe``, every level at rho = 0 (the schema's default), and what the run folder
tells about it.

The step stored in tests/data/deepmimic_humanoid_step1.npz was recorded (``run
--record-stacks``) from the experiment below: on it the direct and compiled backends took
Clarabel's answer to the hand level (0.69 off its optimality conditions) and left the torso
level at 22.87 where 0.0075 is reachable."""

import json

import numpy as np
import pytest
import yaml
from run_cli import hqpbench

from hqpbench.bench.reference import kkt_gaps
from hqpbench.hqp import HierarchicalSolver, Level

DATA = __import__("pathlib").Path(__file__).parent / "data" / "deepmimic_humanoid_step1.npz"
BACKENDS = ("cvxpy", "direct", "compiled")


def _recorded_levels():
    raw = np.load(DATA)
    return [Level(A=raw[f"A{k}"], b=raw[f"b{k}"], C=raw[f"C{k}"], d=raw[f"d{k}"], rho=float(raw[f"rho{k}"]),
                  name=str(name)) for k, name in enumerate(raw["names"])]


@pytest.mark.parametrize("backend", BACKENDS)
def test_every_backend_solves_the_recorded_step_optimally_in_each_set(backend):
    """Each level's optimum passes the optimality certificate inside the set Algorithm 1 builds
    from the optima above it (bench.reference.kkt_gaps, written apart from the cascade). The
    cvxpy backend's DAQP runs on cvxpy's canonical form with a proximal weight of 1e-4, which
    leaves its posture optimum 1e-5 outside that set (measured); the other two meet it to 1e-8."""
    levels = _recorded_levels()
    sol = HierarchicalSolver(backend=backend).solve(levels)
    feasible = 1e-4 if backend == "cvxpy" else 1e-8
    for (stationarity, infeasibility), report in zip(kkt_gaps(levels, [r.optimum for r in sol.levels]), sol.levels):
        assert stationarity <= 1e-6 and infeasibility <= feasible, (report.name, stationarity, infeasibility)


def test_the_backends_agree_on_the_recorded_step():
    """The values agree (on main the torso level read 22.87 with direct and compiled, 0.0075
    with cvxpy): direct and compiled to 1e-9, cvxpy within its canonical form's 1e-4."""
    levels = _recorded_levels()
    values = {b: [r.value for r in HierarchicalSolver(backend=b).solve(levels).levels] for b in BACKENDS}
    np.testing.assert_allclose(values["compiled"], values["direct"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(values["cvxpy"], values["direct"], rtol=1e-4, atol=1e-9)
    assert values["direct"][2] < 0.01  # the torso level: 0.0075 reachable


def _humanoid_experiment(folder, steps=60, velocity=True):
    described = hqpbench("describe", "pybullet_data:humanoid/humanoid.urdf", "-o", folder / "humanoid.yaml",
                         "--samples", 200, cwd=folder)
    assert described.returncode == 0, described.stderr
    experiment = {
        "name": "deepmimic_reach", "robot": "humanoid.yaml", "initial_posture": "neutral", "dt": 0.01,
        "steps": steps,
        "obstacles": [{"name": "ball", "shape": "sphere", "position": [0.35, 0.2, 0.95], "radius": 0.1}],
        "constraints": [{"type": "joint_limits", "gain": 0.5, "margin": 0.02, "velocity": velocity},
                        {"type": "collision", "gain": 0.5, "d_min": 0.01, "self_pairs": True,
                         "obstacle_links": ["right_elbow", "right_wrist"]}],
        "levels": [{"name": "hand", "tasks": [{"type": "position", "frame": "right_wrist",
                                               "target": [0.8, 0.5, 1.1], "gain": 1.0}]},
                   {"name": "torso", "tasks": [{"type": "orientation", "frame": "chest", "gain": 1.0}]},
                   {"name": "posture", "tasks": [{"type": "posture", "gain": 0.5, "reference": "neutral"}]}],
    }
    path = folder / "deepmimic_reach.yaml"
    path.write_text(yaml.safe_dump(experiment))
    return path


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_humanoid_run_at_rho_0_keeps_its_constraints_and_speed_bounds(tmp_path, backend):
    experiment = _humanoid_experiment(tmp_path)
    out = hqpbench("run", experiment, "--backend", backend, "--quiet", "--strict", "--record-stacks", "-o", "runs",
                   cwd=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    from hqpbench.run_folder import RunFolder

    run = RunFolder.open(next((tmp_path / "runs").iterdir()))
    n, stacks = run.stacks()
    qdot = run.qdot.data[:, 1:]
    assert run.steps == 60 and len(stacks) == 60
    for k, levels in enumerate(stacks):
        constraints = levels[0]  # recomputed here from the recorded rows, not read from levels.csv
        broken = constraints["C"] @ qdot[k] - constraints["d"]
        assert broken.max() <= 1e-6, (k, broken.max())
    # the joints' speed bound: the URDF gives none, so the stated default, 3 rad/s
    assert np.abs(qdot).max() <= 3.0 + 1e-6
    summary = json.loads((run.path / "summary.json").read_text())
    assert summary["violations"] == []
    assert max(v["value"] for v in summary["max_qdot"].values()) == pytest.approx(np.abs(qdot).max())


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_humanoid_reaching_between_bars_at_rho_0_keeps_its_constraints_every_step(tmp_path, backend):
    """Scenario 1 (free-flyer, both feet and the CoM held on the constraints level, the hand
    reaching between two bars) with every level at rho = 0: the constraints level's rows, feet
    and CoM equalities included, hold at the command of every step (recomputed from the
    recorded rows), five solves a step each within 1e-9."""
    out = hqpbench("run", "scenario1_prioritized", "--backend", backend, "--quiet", "--record-stacks", "--strict",
                   "--set", "steps=300", "--set", "levels[0].rho=0", "--set", "levels[1].rho=0", "-o", "runs",
                   cwd=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    from hqpbench.run_folder import RunFolder

    run = RunFolder.open(next((tmp_path / "runs").iterdir()))
    _, stacks = run.stacks()
    qdot = run.qdot.data[:, 1:]
    assert len(stacks) == 300
    for k, levels in enumerate(stacks):
        c = levels[0]
        assert c["A"].shape[0] == 14  # the feet (6 rows each) and the CoM (2) are there as equalities
        if c["C"].shape[0]:
            broken = (c["C"] @ qdot[k] - c["d"]) / np.maximum(1.0, np.abs(c["d"]))
            assert broken.max() <= 5e-9, (k, broken.max())
        # the equalities at their optimum: the feet and CoM rows are met where they can be
        residual = c["A"] @ qdot[k] - c["b"]
        best = c["A"] @ np.linalg.lstsq(c["A"], c["b"], rcond=None)[0] - c["b"]
        assert np.linalg.norm(residual) <= np.linalg.norm(best) + 1e-6, k
