"""Sweep samples: a grid is the product, a range's points are where the scale says, random and
Latin hypercube samples stay in their ranges and the hypercube fills every stratum once."""

import itertools
import math

import numpy as np
import pytest

from hqpbench.exceptions import InputFileError
from hqpbench.study import space
from hqpbench.yamlio import Node


def _params(doc, need_num=True):
    return space.parameters(Node(doc, "sweep.yaml", "parameters"), need_num)


def test_a_grid_is_the_product_of_every_parameters_values_in_order():
    params = _params({"dt": {"values": [0.01, 0.02]}, "levels[0].rho": {"range": [1e-3, 1e-1], "log": True, "num": 3},
                      "steps": [10, 20]})
    found = space.variants(params, "grid", None, 0, Node({}, "sweep.yaml"))
    rho = [1e-3, 1e-2, 1e-1]
    expected = [dict(zip(["dt", "levels[0].rho", "steps"], c)) for c in itertools.product([0.01, 0.02], rho, [10, 20])]
    assert len(found) == 12
    for got, want in zip(found, expected):
        assert got.keys() == want.keys()
        assert got["dt"] == want["dt"] and got["steps"] == want["steps"]
        assert math.isclose(got["levels[0].rho"], want["levels[0].rho"], rel_tol=1e-12)


def test_a_linear_range_is_evenly_spaced_and_an_integer_range_rounds():
    (p,) = _params({"x": {"range": [0.0, 1.0], "num": 5}})
    np.testing.assert_allclose(p.grid(), [0.0, 0.25, 0.5, 0.75, 1.0])
    (n,) = _params({"n": {"range": [1, 10], "integer": True, "num": 4}})
    assert n.grid() == [1, 4, 7, 10] and all(isinstance(v, int) for v in n.grid())


def test_zip_pairs_the_ith_values_and_refuses_unequal_lengths():
    params = _params({"a": [1, 2, 3], "b": [4, 5, 6]})
    assert space.variants(params, "zip", None, 0, Node({}, "f")) == [{"a": 1, "b": 4}, {"a": 2, "b": 5},
                                                                     {"a": 3, "b": 6}]
    with pytest.raises(InputFileError, match="equally many"):
        space.variants(_params({"a": [1, 2], "b": [4]}), "zip", None, 0, Node({}, "f"))


@pytest.mark.parametrize("sample", ["random", "lhs"])
def test_random_and_lhs_samples_stay_in_their_ranges_and_are_seeded(sample):
    params = _params({"g": {"range": [0.1, 2.0], "log": True}, "k": {"range": [2, 5], "integer": True},
                      "c": {"values": ["a", "b"]}}, need_num=False)
    one = space.variants(params, sample, 40, 7, Node({}, "f"))
    assert one == space.variants(params, sample, 40, 7, Node({}, "f"))
    assert one != space.variants(params, sample, 40, 8, Node({}, "f"))
    for v in one:
        assert 0.1 <= v["g"] <= 2.0 and v["k"] in (2, 3, 4, 5) and v["c"] in ("a", "b")
    assert {v["k"] for v in one} == {2, 3, 4, 5}  # 40 draws: every integer of the range appears


def test_a_latin_hypercube_puts_one_point_in_every_stratum_of_every_parameter():
    params = _params({"x": {"range": [-1.0, 3.0]}, "y": {"range": [1e-4, 1e-1], "log": True}}, need_num=False)
    n = 16
    found = space.variants(params, "lhs", n, 3, Node({}, "f"))
    x = np.array([v["x"] for v in found])
    y = np.array([v["y"] for v in found])
    strata_x = np.floor((x + 1.0) / 4.0 * n).astype(int)
    strata_y = np.floor((np.log(y) - np.log(1e-4)) / (np.log(1e-1) - np.log(1e-4)) * n).astype(int)
    assert sorted(strata_x) == list(range(n)) and sorted(strata_y) == list(range(n))


@pytest.mark.parametrize("doc, message", [
    ({"levels[": [1]}, "not a key path"),
    ({"dt": {"values": []}}, "non-empty list"),
    ({"dt": {"range": [1.0, 0.5], "num": 3}}, "low < high"),
    ({"dt": {"range": [0.0, 1.0], "log": True, "num": 3}}, "log range needs low > 0"),
    ({"dt": {"range": [0.0, 1.0]}}, "needs num"),
    ({"dt": {"values": [1], "range": [0, 1]}}, "exactly one of values"),
    ({"dt": {"values": [1], "log": True}}, "applies to a range only"),
])
def test_a_bad_parameter_is_one_message_naming_its_key(doc, message):
    with pytest.raises(InputFileError, match=message) as info:
        _params(doc)
    assert "sweep.yaml" in str(info.value)


def test_a_grid_of_too_many_variants_is_refused_before_it_is_built():
    params = _params({f"p{i}": list(range(10)) for i in range(6)})
    with pytest.raises(InputFileError, match="1000000 variants"):
        space.variants(params, "grid", None, 0, Node({}, "f"))
