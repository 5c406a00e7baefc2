"""The runner with fake entrants: a crash and a hang are recorded and the run goes on, an
interrupted run resumes without solving anything twice, and the report's table is the fakes'."""

import json
import os
import time

import numpy as np
import pytest

from hqpbench.bench.reference import algorithm1_literal
from hqpbench.benchmark import entrants, runner, session
from hqpbench.benchmark.problem import read_index


class Exact:
    solves = "hqp"

    def solve(self, levels):
        return algorithm1_literal(levels)[0]


class Quick:
    def solve(self, levels):
        return np.zeros(levels[0].A.shape[1])


class Crash:
    def solve(self, levels):
        os._exit(3)


class Hang:
    def solve(self, levels):
        time.sleep(600)


class Wrong:
    def solve(self, levels):
        return np.full(levels[0].A.shape[1], 7.0)


FAKES = {"exact": Exact, "quick": Quick, "crash": Crash, "hang": Hang, "wrong": Wrong}


@pytest.fixture
def fakes(monkeypatch):
    monkeypatch.setattr(entrants, "registry", lambda: dict(FAKES))  # workers are forked: they see it too


def test_a_crash_and_a_hang_are_recorded_and_the_run_goes_on(fakes, tmp_path):
    index = read_index("closed_form")
    index["problems"] = index["problems"][:3]
    t0 = time.monotonic()
    rows = runner.run([index], ["crash", "hang", "quick"], tmp_path, time_limit=0.3)
    assert time.monotonic() - t0 < 600  # not a speed check: each hang sleeps 600 s unless killed
    by = {}
    for r in rows:
        by.setdefault(r["solver"], []).append(r["status"])
    assert by == {"crash": ["crashed"] * 3, "hang": ["timeout"] * 3, "quick": ["solved"] * 3}
    assert len((tmp_path / "results.jsonl").read_text().splitlines()) == 9


def test_a_resumed_run_solves_only_what_is_missing(fakes, tmp_path):
    index = read_index("closed_form")
    first = runner.run([index], ["exact"], tmp_path, time_limit=5)
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    (tmp_path / "results.jsonl").write_text("\n".join(lines[:5]) + "\n" + lines[5][:20])  # a kill mid-line
    calls = []
    again = runner.run([index], ["exact"], tmp_path, time_limit=5, progress=lambda d, t, r: calls.append(r))
    assert len(calls) == len(first) - 5 and len(again) == len(first)
    kept = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines() if line.endswith("}")]
    assert sorted(r["problem"] for r in kept) == sorted(e["name"] for e in index["problems"])
    assert runner.run([index], ["exact"], tmp_path, time_limit=5, progress=lambda d, t, r: calls.append(r)) and \
        len(calls) == len(first) - 5  # nothing left to run


def test_the_report_scores_the_fakes(fakes, tmp_path):
    result = session.run_benchmark(["closed_form"], ["exact", "wrong"], tmp_path, time_limit=5, command="test")
    lines = {s["solver"]: s for s in result["summary"]}
    assert lines["exact"]["success_default"] == 1.0 and lines["wrong"]["success_low"] == 0.0
    assert lines["wrong"]["n_inaccurate"] == lines["wrong"]["problems"] == len(read_index("closed_form")["problems"])
    text = (tmp_path / "REPORT.md").read_text()
    assert "| exact | 100 % | 100 % |" in text and "| wrong | 0 % | 0 % | 0 % |" in text
    assert "wrong: 18 not within the tier" in text and (tmp_path / "profile_closed_form_cold.png").is_file()
    assert (tmp_path / "accuracy_closed_form_cold.png").is_file() and "accuracy_closed_form_cold.png" in text


def test_a_sequence_is_timed_cold_and_warm_in_order(fakes, tmp_path):
    index = read_index("robots")
    index["problems"] = [e for e in index["problems"] if e["sequence"] == "panda"][:4]
    rows = runner.run([index], ["exact"], tmp_path, time_limit=10)
    assert [(r["mode"], r["problem"]) for r in rows] == \
        [("cold", e["name"]) for e in index["problems"]] + [("warm", e["name"]) for e in index["problems"]]
