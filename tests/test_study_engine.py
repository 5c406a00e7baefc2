"""The dispatcher between a study and its engine: a variant the engine cancels on its own (a
Dask scheduler forgets the tasks of a killed worker) runs again; one cancelled after a signal
is not recorded; every variant gives exactly one outcome."""

import concurrent.futures as cf

import pytest

from hqpbench.study.engine import MAX_ATTEMPTS, Dispatcher


class CancellingEngine:
    """Each task's first ``cancel`` submissions come back cancelled, then it completes."""

    slots, in_flight = 1, 2

    def __init__(self, cancel: int):
        self.cancel, self.submitted = cancel, []

    def submit(self, task):
        self.submitted.append(task)
        future = cf.Future()
        if self.submitted.count(task) <= self.cancel:
            future.cancel()
        else:
            future.set_result({"id": task, "status": "completed", "attempt": self.submitted.count(task)})
        return future

    def wait(self, pending, timeout=None):
        return set(pending), set()

    def interrupt(self, futures):
        for f in futures:
            f.cancel()


class Task(str):
    """A variant job as the dispatcher sees it: its id and its index."""

    vid = property(lambda self: str(self))
    index = property(lambda self: int(self[1:]))


def test_a_variant_the_engine_cancels_runs_again_and_is_recorded_once():
    engine = CancellingEngine(cancel=1)
    outcomes = list(Dispatcher(engine, [Task("v1"), Task("v2"), Task("v3")]))
    assert sorted(o["id"] for o in outcomes) == ["v1", "v2", "v3"]
    assert all(o["status"] == "completed" and o["attempt"] == 2 for o in outcomes)
    assert sorted(engine.submitted) == ["v1", "v1", "v2", "v2", "v3", "v3"]


def test_a_variant_cancelled_every_time_fails_with_the_reason():
    outcomes = list(Dispatcher(CancellingEngine(cancel=MAX_ATTEMPTS), [Task("v1")]))
    assert [(o["vid"], o["status"], o["error"]) for o in outcomes] == [
        ("v1", "failed", f"the engine cancelled it {MAX_ATTEMPTS} times")]


def test_after_a_signal_a_cancelled_variant_is_not_recorded_nor_resubmitted():
    engine = CancellingEngine(cancel=1)
    dispatcher = Dispatcher(engine, [Task("v1"), Task("v2")])
    dispatcher._fill()
    assert dispatcher.drain() == []  # both came back cancelled: nothing ran to its end
    assert engine.submitted == ["v1", "v2"]


def test_a_scheduler_file_is_read_once_whole_not_when_it_first_exists(tmp_path):
    """Dask writes the file in place: an empty or cut file is waited on, not parsed (CI once
    read it empty)."""
    import threading

    from hqpbench.exceptions import StudyEngineError
    from hqpbench.study.engine import scheduler_file_address

    file = tmp_path / "scheduler.json"
    file.write_text('{"addr')
    writer = threading.Timer(0.3, lambda: file.write_text('{"address": "tcp://127.0.0.1:4321", "id": "x"}'))
    writer.start()
    try:
        assert scheduler_file_address(file, timeout=10, poll=0.02) == "tcp://127.0.0.1:4321"
    finally:
        writer.cancel()
    file.write_text("")
    with pytest.raises(StudyEngineError, match="scheduler.json within 0.2 s"):
        scheduler_file_address(file, timeout=0.2, poll=0.02)
