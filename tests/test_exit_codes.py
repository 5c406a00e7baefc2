"""Every error class has an explicit exit code, the documented one; none falls through."""

import importlib
import inspect
import pkgutil
import re
from pathlib import Path

import hqpbench
from hqpbench.cli import EXIT_BAD_INPUT, EXIT_CAN, EXIT_SOLVE_FAILED, EXIT_UNAVAILABLE, exit_codes
from hqpbench.exceptions import HQPBenchError

ROOT = Path(__file__).resolve().parents[1]


def _error_classes() -> set[type]:
    for info in pkgutil.walk_packages(hqpbench.__path__, "hqpbench."):
        if info.name.endswith(("__main__",)):
            continue
        try:
            importlib.import_module(info.name)
        except ImportError:  # an optional package (dask) this module needs
            continue
    found, todo = set(), [HQPBenchError]
    while todo:
        for sub in todo.pop().__subclasses__():
            found.add(sub)
            todo.append(sub)
    return {c for c in found if c.__module__.startswith("hqpbench")}


def test_every_error_class_is_listed():
    missing = _error_classes() - set(exit_codes())
    assert not missing, sorted(c.__name__ for c in missing)


def test_codes_follow_the_kind_of_error():
    codes = exit_codes()
    for cls, code in codes.items():
        if issubclass(cls, ImportError):
            assert code == EXIT_UNAVAILABLE, cls  # a package or solver that is not installed
        elif cls.__name__ == "DiskFullError":
            assert code == EXIT_SOLVE_FAILED  # the run stops, its folder marked failed
        elif issubclass(cls, OSError):
            assert code == EXIT_CAN, cls
        else:
            assert code in (EXIT_BAD_INPUT, EXIT_SOLVE_FAILED), cls


def test_the_documented_table_is_the_code():
    """docs/exit-codes.md lists every class with its code."""
    text = (ROOT / "docs" / "exit-codes.md").read_text()
    rows = dict(re.findall(r"^\| `(\w+)` \| (\d) \|", text, re.M))
    assert {c.__name__: str(code) for c, code in exit_codes().items()} == rows
    assert inspect.isfunction(exit_codes)
