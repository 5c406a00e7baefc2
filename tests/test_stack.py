import pytest

from hqpbench.exceptions import InvalidStackError
from hqpbench.hqp import HierarchicalSolver, Level, validate_stack


def test_empty_stack_is_refused():
    with pytest.raises(InvalidStackError, match="empty"):
        HierarchicalSolver().solve([])


def test_levels_of_different_widths_are_refused():
    with pytest.raises(InvalidStackError, match="different numbers of variables"):
        validate_stack([Level(A=[[1, 0]], b=[0]), Level(A=[[1, 0, 0]], b=[0])])


def test_a_level_without_rows_is_widened():
    levels = validate_stack([Level(A=[[1, 0, 0]], b=[0]), Level(name="empty")])
    assert levels[1].A.shape == (0, 3) and levels[1].C.shape == (0, 3)


def test_non_level_entries_are_refused():
    with pytest.raises(InvalidStackError, match="not a Level"):
        validate_stack([{"A": [[1]]}])


def test_negative_band_is_refused():
    with pytest.raises(InvalidStackError, match="band"):
        HierarchicalSolver(band=-1.0)
