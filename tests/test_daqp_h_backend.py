"""backend: daqp-h, DAQP's own hierarchical solve of a whole rho = 0 stack, against the closed
forms of the benchmark set and against the compiled cascade on a robot run."""

import subprocess
import sys

import numpy as np
import pytest

from hqpbench.benchmark.problem import load_set
from hqpbench.hqp import HierarchicalSolver, InvalidStackError, Level

#: closed forms whose rows depend on the rows of a level above (the recursive pseudo-inverse
#: stacks): DAQP's hierarchy hands them down as soft rows and misses (docs/benchmark.md)
DEPENDENT = {"pinv1", "pinv3", "pinv5"}


def test_rho_0_closed_forms_are_met():
    solved = 0
    for problem in load_set("closed_form"):
        if any(lv.rho for lv in problem.levels) or problem.name in DEPENDENT:
            continue
        sol = HierarchicalSolver(backend="daqp-h").solve(problem.levels)
        scale = max(1.0, np.abs(problem.x).max())
        assert np.abs(sol.x - problem.x).max() <= 1e-6 * scale, problem.name
        for report, value in zip(sol.levels, problem.values):
            assert abs(report.value - value) <= 1e-6 * max(1.0, abs(value)), (problem.name, report.name)
            assert report.solver == "daqp-h" and not report.fallback
        solved += 1
    assert solved >= 10


def test_a_regularised_level_is_refused_naming_it():
    levels = [Level(C=[[1.0, 1.0]], d=[1.0], name="line"), Level(A=np.eye(2), b=[2.0, 0.5], name="reach", rho=0.1)]
    with pytest.raises(InvalidStackError, match=r"level 2 \('reach'\) has rho = 0.1"):
        HierarchicalSolver(backend="daqp-h").solve(levels)


def test_options_it_does_not_have_are_refused():
    with pytest.raises(TypeError, match="unexpected keyword argument 'warm_start' for backend 'daqp-h'"):
        HierarchicalSolver(backend="daqp-h", warm_start=True)
    levels = [Level(A=[[1.0, 0.0]], b=[1.0])]
    with pytest.raises(InvalidStackError, match="band=0.1"):
        HierarchicalSolver(backend="daqp-h", band=0.1).solve(levels)


def test_a_rho_0_robot_run_follows_the_compiled_cascade(tmp_path):
    """The xArm6 reach (every level rho = 0): the same joint velocities, step by step."""
    from hqpbench.run_folder import RunFolder

    qdot = {}
    for backend in ("daqp-h", "compiled"):
        out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "run", "xarm6_reach", "--backend", backend,
                              "--set", "steps=15", "-o", str(tmp_path / backend), "--quiet"],
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        (folder,) = (tmp_path / backend).iterdir()
        qdot[backend] = RunFolder.open(folder).series("qdot").data
    np.testing.assert_allclose(qdot["daqp-h"], qdot["compiled"], rtol=0, atol=1e-6)


def test_the_cli_refuses_a_regularised_experiment_in_one_line(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "run", "scenario1_prioritized", "--backend", "daqp-h",
                          "--set", "steps=3", "-o", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "solves rho = 0 stacks only" in lines[0] and "Traceback" not in out.stderr
