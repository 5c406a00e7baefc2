"""The benchmarks' split of a step: time inside a module's functions, and nothing left patched."""

from __future__ import annotations

import time
import types

import pytest

from hqpbench.bench.timed_calls import calls_timed


def test_time_inside_the_named_functions_is_counted_and_they_are_restored():
    def slow(x, pause=0.02):
        time.sleep(pause)
        return 2 * x

    def fast():
        return "untimed"

    module = types.SimpleNamespace(slow=slow, fast=fast)
    with calls_timed(module, ("slow",)) as spent:
        assert module.slow(3, pause=0.02) == 6 and module.fast() == "untimed"
        assert module.slow is not slow and module.fast is fast
        after_one = spent[0]
        spent[0] = 0.0  # a caller's per-step reset
        module.slow(1, pause=0.01)
    assert after_one >= 0.02 and spent[0] >= 0.01  # sleeps are never shorter than asked
    assert module.slow is slow


def test_the_functions_are_restored_when_the_block_fails():
    module = types.SimpleNamespace(f=len)
    with pytest.raises(RuntimeError), calls_timed(module, ("f",)):
        raise RuntimeError("boom")
    assert module.f is len
