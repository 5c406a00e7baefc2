"""The compiled backend (hqp/_core.pyx) against the Python direct backend it compiles, and
against the benchmark sets' certified references (computed without either).

Agreement is 1e-10 (relative to max(1, |x|)) where DAQP's answer is exact to round-off: the
closed forms, the scale stacks, the robot steps of Scenarios 1 and 2 and the Panda, the
HRP-2-sized stack over a control sequence. On the adversarial stacks with rho = 0 levels DAQP
iterates the proximal point of a singular Hessian to its own tolerance, and the direct backend
differs from itself by up to 8e-9 between a cold and a warm start (measured on seeded stacks):
there the two agree to 1e-8 and the compiled answer is no further from the reference than the
direct one. The KUKA steps are left out of agreement: they are ill-conditioned (docs/benchmark.md:
1e-10 on the reach level moves the posture level by 4).
"""

import logging
import os

import numpy as np
import pytest

from hqpbench.bench.solver_bench import hrp2_sized_stack
from hqpbench.benchmark.problem import load_set
from hqpbench.hqp import HierarchicalSolver, Level, core
from hqpbench.hqp.backends import compiled_backend

pytestmark = pytest.mark.skipif(core.compiled_module() is None and not os.environ.get("HQPBENCH_REQUIRE_COMPILED"),
                                reason="the compiled core is not built (no C compiler at install)")


def _pair(levels, warm_start=False):
    direct = HierarchicalSolver(backend="direct", warm_start=warm_start).solve(levels)
    compiled_solver = HierarchicalSolver(backend="compiled", warm_start=warm_start)
    return direct, compiled_solver.solve(levels), compiled_solver


def _gap(a, b) -> float:
    return float(np.abs(a - b).max() / max(1.0, np.abs(a).max()))


def _declined(solver) -> int:
    return sum(backend.declined for backend in solver._compiled.values())


def test_the_compiled_core_is_built_where_the_install_had_a_compiler():
    # CI installs with a compiler and sets HQPBENCH_REQUIRE_COMPILED: a build that silently fell
    # back to Python would otherwise only show as a slower benchmark
    assert core.compiled_module() is not None
    assert core.describe().startswith("compiled")


@pytest.mark.parametrize("name", ["closed_form", "scale"])
def test_the_exact_sets_agree_with_the_direct_backend_to_1e_10(name):
    for problem in load_set(name):
        # where the vendored DAQP calls a level infeasible that the daqp package solves (measured:
        # level 3 of n136_m1000_p4, 1212 rows in 64 dimensions, round-off) the core declines and
        # the Python cascade answers: agreement either way
        direct, compiled, solver = _pair(problem.levels)
        assert _gap(direct.x, compiled.x) <= 1e-10, problem.name
        for a, b in zip(direct.levels, compiled.levels):
            assert abs(a.value - b.value) <= 1e-10 * max(1.0, abs(a.value)), (problem.name, a.name)
            assert (a.solver, a.status, a.fallback) == (b.solver, b.status, b.fallback), (problem.name, a.name)
        if problem.certificate == "closed form":
            assert _gap(problem.x, compiled.x) <= 1e-9, problem.name


def test_robot_steps_solved_in_sequence_agree_with_the_direct_backend_to_1e_10():
    """Warm-started from step to step, as in a run (each backend keeps its own DAQP workspaces)."""
    problems = [p for p in load_set("robots") if not p.name.startswith("kuka")]
    direct, compiled = HierarchicalSolver(backend="direct"), HierarchicalSolver(backend="compiled")
    for problem in problems:
        a, b = direct.solve(problem.levels), compiled.solve(problem.levels)
        assert _gap(a.x, b.x) <= 1e-10, problem.name
        assert [r.solver for r in a.levels] == [r.solver for r in b.levels], problem.name
        if problem.certified:
            assert _gap(problem.x, b.x) <= 1e-7, problem.name
    assert _declined(compiled) == 0
    assert len({p.sequence for p in problems}) == 3


def test_the_hrp2_sized_stack_agrees_over_a_control_sequence():
    direct, compiled = HierarchicalSolver(backend="direct"), HierarchicalSolver(backend="compiled")
    for step in range(60):
        levels = hrp2_sized_stack(0, step)
        a, b = direct.solve(levels), compiled.solve(levels)
        assert _gap(a.x, b.x) <= 1e-10, step
        for ra, rb in zip(a.levels, b.levels):
            np.testing.assert_allclose(rb.optimum, ra.optimum, rtol=0, atol=1e-10 * max(1.0, np.abs(a.x).max()))
    assert _declined(compiled) == 0


def test_adversarial_stacks_are_solved_no_worse_than_by_the_direct_backend():
    for problem in load_set("adversarial"):
        direct, compiled, _ = _pair(problem.levels)
        assert _gap(direct.x, compiled.x) <= 1e-8, problem.name
        if problem.certified:
            scale = max(1.0, np.abs(problem.x).max())
            off_direct = np.abs(direct.x - problem.x).max() / scale
            off_compiled = np.abs(compiled.x - problem.x).max() / scale
            assert off_compiled <= max(1e-9, 10 * off_direct), problem.name


def test_where_daqp_fails_the_python_cascade_answers_with_the_direct_backends_reports():
    """A KUKA step on which DAQP calls a level infeasible until the implicit equalities are
    eliminated: the compiled core declines, and the answer is the direct backend's, bit for bit."""
    declined = 0
    for problem in load_set("robots"):
        if not problem.name.startswith("kuka"):
            continue
        direct, compiled, solver = _pair(problem.levels)
        if _declined(solver):
            declined += 1
            np.testing.assert_array_equal(compiled.x, direct.x)
            assert [(r.solver, r.fallback, r.status) for r in compiled.levels] == \
                [(r.solver, r.fallback, r.status) for r in direct.levels]
            assert compiled.backend == "compiled"
    assert declined >= 1  # measured: 21 of the 40 KUKA steps


def test_a_failure_of_every_solver_is_the_direct_backends_error():
    from hqpbench.hqp import LevelSolveError

    levels = [Level(C=[[1.0, 0.0], [-1.0, 0.0]], d=[-1.0, -1.0], name="top"), Level(A=[[0.0, 1.0]], b=[1.0])]
    for backend in ("direct", "compiled"):
        hqp = HierarchicalSolver(backend=backend, fallback=None)
        compiled = hqp.backend_for((2, ((0, 2), (1, 0))))
        compiled._impl.settings["iter_limit"] = 1  # read again by the compiled core: a real DAQP failure
        with pytest.raises(LevelSolveError, match="level 0 \\('top'\\)"):
            hqp.solve(levels)


@pytest.mark.parametrize("options", [{"band": 0.01}, {"soft_rows": False}, {"solver": "clarabel"}])
def test_options_the_core_does_not_read_are_solved_by_the_python_cascade(options):
    levels = hrp2_sized_stack(0, 0)
    direct = HierarchicalSolver(backend="direct", **options).solve(levels)
    solver = HierarchicalSolver(backend="compiled", **options)
    compiled = solver.solve(levels)
    np.testing.assert_array_equal(compiled.x, direct.x)
    assert not next(iter(solver._compiled.values()))._usable


def test_reset_forgets_the_warm_starts():
    """After reset the next solve is a fresh solver's, bit for bit."""
    solver = HierarchicalSolver(backend="compiled")
    for step in range(5):
        solver.solve(hrp2_sized_stack(1, step))
    solver.reset()
    again = solver.solve(hrp2_sized_stack(1, 7))
    fresh = HierarchicalSolver(backend="compiled").solve(hrp2_sized_stack(1, 7))
    np.testing.assert_array_equal(again.x, fresh.x)


def test_without_the_extension_the_compiled_backend_is_the_python_cascade_said_once(monkeypatch, caplog):
    monkeypatch.setattr(core, "compiled_module", lambda: None)
    levels = hrp2_sized_stack(0, 0)
    direct = HierarchicalSolver(backend="direct").solve(levels)
    solver = HierarchicalSolver(backend="compiled")
    np.testing.assert_array_equal(solver.solve(levels).x, direct.x)
    assert not next(iter(solver._compiled.values()))._usable


def test_the_missing_extension_is_logged_once(monkeypatch, caplog):
    import builtins

    real_import = builtins.__import__

    def no_core(name, globals=None, locals=None, fromlist=(), level=0):
        if name == "_core" or (fromlist and "_core" in fromlist and level == 1):
            raise ImportError("No module named 'hqpbench.hqp._core'")
        return real_import(name, globals, locals, fromlist, level)

    core.compiled_module.cache_clear()
    monkeypatch.setattr(builtins, "__import__", no_core)
    try:
        with caplog.at_level(logging.WARNING, logger="hqpbench.hqp.core"):
            logging.getLogger("hqpbench").setLevel(logging.WARNING)
            for _ in range(3):
                HierarchicalSolver(backend="compiled").solve(hrp2_sized_stack(0, 0))
        said = [r for r in caplog.records if "pure-Python cascade" in r.getMessage()]
        assert len(said) == 1
        assert core.describe().startswith("pure Python")
    finally:
        monkeypatch.undo()
        core.compiled_module.cache_clear()
    assert core.compiled_module() is not None
    assert compiled_backend.CompiledBackend.name == "compiled"


def test_reusing_daqps_factorisation_changes_only_round_off():
    """The HRP-2-sized stack keeps its rows from step to step (only the targets move), so the
    core skips refactorising H: the answers are those of a core that refactorises every step,
    to round-off (DAQP restarts its working-set factors when H is updated: 1e-13 measured)."""
    reuse, again = HierarchicalSolver(backend="compiled"), HierarchicalSolver(backend="compiled",
                                                                              reuse_factorisation=False)
    for step in range(30):
        levels = hrp2_sized_stack(2, step)
        a, b = reuse.solve(levels).x, again.solve(levels).x
        assert _gap(b, a) <= 1e-11, step


def test_a_run_with_the_compiled_backend_steps_as_the_direct_one(tmp_path):
    """Scenario 1 (the humanoid, 33 collision pairs) for 40 steps: the recorded joint velocities
    and level values of the two backends' run folders."""
    from hqpbench.experiment import load_experiment, run_experiment
    from hqpbench.experiment.shipped import experiment_path
    from hqpbench.run_folder import RunFolder

    runs = {}
    for backend in ("direct", "compiled"):
        config = load_experiment(experiment_path("scenario1_prioritized"), [("steps", 40)])
        result = run_experiment(config, out_dir=tmp_path / backend, backend=backend)
        assert result.status == "completed"
        runs[backend] = RunFolder.open(result.path)
    a, b = (runs[k].series("qdot").data for k in ("direct", "compiled"))
    assert a.shape == b.shape and a.shape[0] == 40
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * max(1.0, np.abs(a).max()))
    va, vb = (runs[k].series("levels").data for k in ("direct", "compiled"))
    np.testing.assert_allclose(vb, va, rtol=1e-8, atol=1e-12)
