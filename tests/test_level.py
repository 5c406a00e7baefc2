import numpy as np
import pytest

from hqpbench.exceptions import InvalidStackError
from hqpbench.hqp import Level


def test_arrays_are_copied_and_read_only():
    A = np.array([[1.0, 2.0]])
    lv = Level(A=A, b=[3.0])
    A[0, 0] = 99.0
    assert lv.A[0, 0] == 1.0
    with pytest.raises(ValueError):
        lv.A[0, 0] = 5.0


def test_value_is_equality_residual_plus_inequality_violation():
    lv = Level(A=[[1, 0]], b=[1], C=[[0, 1], [0, -1]], d=[0, 0])
    x = np.array([3.0, 2.0])  # residual 2, second row satisfied, first violated by 2
    assert lv.value(x) == pytest.approx(4.0 + 4.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(A=[[1, 0]], b=[1, 2]), "A has 1 rows but b has 2"),
        (dict(C=[[1, 0], [0, 1]], d=[1]), "C has 2 rows but d has 1"),
        (dict(A=[[1, 0]], b=[1], C=[[1, 0, 0]], d=[1]), "A has 2 columns but C has 3"),
        (dict(A=[[1, np.nan]], b=[1]), "A[0, 1] is nan"),
        (dict(A=[[1, 0]], b=[np.inf]), "b[0] is inf"),
        (dict(A=[[1, 0]], b=[1], rho=-0.1), "rho=-0.1 must be in [0, 1000]"),
        (dict(A=[["a", 0]], b=[1]), "A is not numeric"),
        (dict(A=[[[1]]], b=[1]), "must be a 2-D matrix"),
    ],
)
def test_bad_input_is_refused_with_a_message(kwargs, message):
    with pytest.raises(InvalidStackError) as err:
        Level(name="bad", **kwargs)
    assert message in str(err.value)
    assert "'bad'" in str(err.value)
