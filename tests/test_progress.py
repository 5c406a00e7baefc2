"""Progress off a terminal: plain lines, every few seconds, the last at 100 %; never a carriage return."""

import io

import hqpbench.progress as progress
from hqpbench.progress import Progress


def test_a_log_gets_plain_lines_and_a_last_one(monkeypatch):
    log = io.StringIO()
    monkeypatch.setattr(progress, "LOG_EVERY", 0.0)
    with Progress(4, "run x", describe=lambda item: f"residual {item}", stream=log) as p:
        for k in range(4):
            p.update(1, k)
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue()
    assert lines[-1].startswith("run x: 4/4 steps (100 %)") and lines[-1].endswith("residual 3")
    assert len(lines) == 4 and "left" in lines[0]


def test_a_quiet_log_waits_and_hidden_prints_nothing(monkeypatch):
    log = io.StringIO()
    with Progress(1000, "run y", stream=log) as p:  # LOG_EVERY 5 s: no line before the end
        for _ in range(999):
            p.update(1)
    assert log.getvalue() == ""
    p.update(1)
    assert log.getvalue().startswith("run y: 1000/1000 steps (100 %)")
    hidden = io.StringIO()
    with Progress(2, "z", hidden=True, stream=hidden) as q:
        q.update(2)
    assert hidden.getvalue() == ""
