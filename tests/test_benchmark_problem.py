"""The benchmark's problem files: what is saved loads back exactly, the same arrays give the same
bytes, and a file whose arrays are not the index's is refused."""

import json

import numpy as np
import pytest

from hqpbench.benchmark.problem import Problem, load_set, problem_digest, read_index, save_set, set_names
from hqpbench.exceptions import InputFileError
from hqpbench.hqp import Level


def _problem(name="p", rho=0.0):
    rng = np.random.default_rng(4)
    levels = (Level(C=rng.standard_normal((3, 4)), d=rng.standard_normal(3), name="top", rho=rho),
              Level(A=rng.standard_normal((2, 4)), b=rng.standard_normal(2), name="task"))
    return Problem(name, levels, rng.standard_normal(4), np.array([0.5, 1.5]), rng.standard_normal((2, 4)), "kkt",
                   "test", ("a", "b"), "seq", 3)


def test_a_set_round_trips_every_array_and_fact(tmp_path):
    saved = [_problem("p0"), _problem("p1", rho=0.1)]
    save_set(tmp_path, "mine", saved, "1", "test")
    loaded = load_set(tmp_path)
    assert [p.name for p in loaded] == ["p0", "p1"]
    for a, b in zip(saved, loaded):
        for la, lb in zip(a.levels, b.levels):
            for key in ("A", "b", "C", "d"):
                assert np.array_equal(getattr(la, key), getattr(lb, key))
            assert la.rho == lb.rho and la.name == lb.name
        assert np.array_equal(a.x, b.x) and np.array_equal(a.values, b.values) and np.array_equal(a.optima, b.optima)
        assert (b.certificate, b.source, b.tags, b.sequence, b.step) == ("kkt", "test", ("a", "b"), "seq", 3)


def test_the_same_arrays_give_the_same_bytes(tmp_path):
    save_set(tmp_path / "one", "s", [_problem()], "1", "")
    save_set(tmp_path / "two", "s", [_problem()], "1", "")
    assert (tmp_path / "one" / "p.npz").read_bytes() == (tmp_path / "two" / "p.npz").read_bytes()


def test_the_digest_sees_every_array_and_rho():
    p = _problem()
    base = problem_digest(p.levels)
    changed = (Level(C=p.levels[0].C, d=p.levels[0].d + 1e-15 * 0 + np.array([0, 0, 1e-12]), name="top"),
               p.levels[1])
    assert problem_digest(changed) != base
    assert problem_digest((Level(C=p.levels[0].C, d=p.levels[0].d, rho=1e-3), p.levels[1])) != base


def test_an_edited_problem_is_refused_by_name(tmp_path):
    save_set(tmp_path, "s", [_problem()], "1", "")
    index = json.loads((tmp_path / "index.json").read_text())
    index["problems"][0]["digest"] = "0" * 64
    (tmp_path / "index.json").write_text(json.dumps(index))
    with pytest.raises(InputFileError, match="p.npz.*not those the index names"):
        load_set(tmp_path)


def test_an_unknown_set_names_the_shipped_ones():
    with pytest.raises(InputFileError, match="closed_form"):
        read_index("no_such_set")


def test_the_shipped_sets_are_small_and_load():
    assert set(set_names()) == {"closed_form", "adversarial", "robots", "scale"}
    total = 0
    for name in set_names():
        index = read_index(name)
        problems = load_set(name)  # every digest checked on the way
        assert len(problems) == len(index["problems"]) >= 6
        total += sum(f.stat().st_size for f in __import__("pathlib").Path(index["folder"]).iterdir())
    assert total < 20e6
