"""The benchmark's problem files: what is saved loads back exactly, the same arrays give the same
bytes, and a file whose arrays are not the index's is refused."""

import json
import re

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


def test_every_shipped_problem_round_trips(tmp_path):
    for name in set_names():
        problems = load_set(name)
        save_set(tmp_path / name, name, problems, "again", "")
        again = load_set(tmp_path / name)
        for a, b in zip(problems, again):
            assert problem_digest(a.levels) == problem_digest(b.levels)
            assert np.array_equal(a.values, b.values) if a.values is not None else b.values is None


class _Payload:  # unpickling this would write a file: the loader must never unpickle
    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def _hostile(tmp_path, arrays, pickled=False, levels=1):
    """A set folder with one problem file made of ``arrays`` (written as .npy members)."""
    import io
    import zipfile

    folder = tmp_path / "hostile"
    folder.mkdir()
    with zipfile.ZipFile(folder / "p.npz", "w") as zf:
        for key, value in arrays.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, value, allow_pickle=pickled)
            zf.writestr(f"{key}.npy", buffer.getvalue())
    entry = {"name": "p", "file": "p.npz", "digest": "0" * 64, "certificate": "none", "n": 2, "levels": levels}
    (folder / "index.json").write_text(json.dumps({"format": 1, "set": "hostile", "problems": [entry]}))
    return folder


def _level():
    return {"A0": np.array([[1.0, 0.0]]), "b0": np.array([1.0]), "C0": np.zeros((0, 2)), "d0": np.zeros(0),
            "rho0": np.float64(0.0)}


@pytest.mark.parametrize("case, said", [
    ("pickle", "Object arrays cannot be loaded"),
    ("shapes", "rows but b has"),
    ("nan", "not a valid stack"),
    ("huge", "not a valid stack"),
    ("million levels", "a count of levels in [1, 1000]"),
    ("stranger", "not an array of a problem"),
])
def test_a_hostile_problem_file_is_refused_in_one_line(tmp_path, case, said):
    n_levels = np.int64(1)
    arrays = {"n": np.int64(2), "levels": n_levels, **_level()}
    if case == "pickle":
        arrays["x"] = np.array([_Payload(str(tmp_path / "ran")), 1], dtype=object)
    elif case == "shapes":
        arrays["b0"] = np.ones(5)
    elif case == "nan":
        arrays["A0"] = np.array([[np.nan, 0.0]])
    elif case == "huge":
        arrays["b0"] = np.array([1e300])
    elif case == "million levels":
        arrays["levels"] = np.int64(10**6)
    elif case == "stranger":
        arrays["payload"] = np.zeros(3)
    folder = _hostile(tmp_path, arrays, pickled=case == "pickle")
    with pytest.raises(InputFileError) as err:
        load_set(folder)
    message = str(err.value)
    assert said in message and "p.npz" in message and "\n" not in message.strip()
    assert not (tmp_path / "ran").exists()  # nothing was unpickled


def test_an_inflated_member_is_refused_before_it_is_read(tmp_path, monkeypatch):
    from hqpbench.benchmark import problem

    monkeypatch.setattr(problem, "MAX_MEMBER_BYTES", 1 << 20)
    arrays = {"n": np.int64(2), "levels": np.int64(1), **_level(), "x": np.zeros(1 << 18)}  # 2 MB of zeros
    folder = _hostile(tmp_path, arrays)
    with pytest.raises(InputFileError, match=r"x\.npy: \d+ bytes inflated, above the 1 MB"):
        load_set(folder)


@pytest.mark.parametrize("entry, said", [
    ({"name": "p", "file": "../../etc/passwd.npz", "digest": "0", "certificate": "none"}, "no path"),
    ({"name": "p", "file": "p.npz", "digest": "0", "certificate": "trust me"}, "valid: closed form"),
    ({"name": 3, "file": "p.npz", "digest": "0", "certificate": "none"}, "problems[0].name"),
])
def test_a_hostile_index_is_refused_in_one_line(tmp_path, entry, said):
    (tmp_path / "index.json").write_text(json.dumps({"format": 1, "problems": [entry]}))
    with pytest.raises(InputFileError, match=re.escape(said)):
        read_index(tmp_path)


def test_the_command_refuses_a_hostile_set_with_exit_2(tmp_path):
    import subprocess
    import sys

    folder = _hostile(tmp_path, {"n": np.int64(2), "levels": np.int64(10**6), **_level()})
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "benchmark", "--set", str(folder), "-o",
                          str(tmp_path / "out"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1 and "p.npz" in out.stderr, out.stderr
