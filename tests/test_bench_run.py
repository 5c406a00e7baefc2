"""bench run: the backends' runs take strict turns, so that machine drift slows them alike."""

from __future__ import annotations

import threading

import pytest

from hqpbench.bench.run_bench import _Turns


def _job(name, steps, log, fail_at=None):
    def job(on_step):
        for k in range(steps):
            if k == fail_at:
                raise RuntimeError(f"{name} failed at {k}")
            log.append((name, k, threading.get_ident()))
            on_step(None)
        log.append((name, "end", threading.get_ident()))
        return name
    return job


def test_jobs_alternate_one_step_each_and_return_in_order():
    log = []
    results = _Turns(2).run([_job("a", 5, log), _job("b", 5, log)])
    assert results == ["a", "b"]
    steps = [(name, k) for name, k, _ in log]
    # a's first step, then b's, ...: the order a scheduler left alone would not guarantee
    assert steps[:10] == [(n, k) for k in range(5) for n in ("a", "b")]


@pytest.mark.parametrize("every", [2, 3])
def test_turns_of_several_steps(every):
    log = []
    _Turns(2, every).run([_job("a", 6, log), _job("b", 6, log)])
    steps = [(name, k) for name, k, _ in log if k != "end"]
    turns = [(n, k) for start in range(0, 6, every) for n in ("a", "b") for k in range(start, start + every)]
    assert steps == turns
    assert {name for name, k, _ in log if k == "end"} == {"a", "b"}
    assert len({tid for name, _, tid in log if name == "a"}) == 1  # each job keeps its thread


def test_a_job_that_ends_early_leaves_the_turns_to_the_other():
    log = []
    results = _Turns(3).run([_job("a", 2, log), _job("b", 6, log), _job("c", 1, log)])
    assert results == ["a", "b", "c"]
    steps = [(name, k) for name, k, _ in log if k != "end"]
    assert steps == [("a", 0), ("b", 0), ("c", 0), ("a", 1), ("b", 1)] + [("b", k) for k in range(2, 6)]


def test_extra_work_runs_in_its_jobs_turn():
    log = []
    results = _Turns(2).run([_job("a", 3, log), _job("b", 3, log)], {0: lambda _info: log.append(("extra", 0, 0))})
    assert results == ["a", "b"]
    names = [name for name, k, _ in log if k != "end"]
    assert names == ["a", "extra", "b"] * 3


@pytest.mark.parametrize("failing", [0, 1])
def test_an_error_in_either_job_stops_both_and_reaches_the_caller(failing):
    log = []
    jobs = [_job("a", 50, log, fail_at=3 if failing == 0 else None),
            _job("b", 50, log, fail_at=3 if failing == 1 else None)]
    with pytest.raises(RuntimeError, match="failed at 3"):
        _Turns(2).run(jobs)
    assert len(log) <= 8  # stopped at the next step, not run to the end
    assert threading.active_count() == 1  # no job left waiting for a turn
