"""`hqpbench benchmark` as a user runs it: a report, bad input in one line, a rebuilt set."""

import json
import subprocess
import sys

import pytest


def hqp(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "hqpbench.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=900)


def test_a_run_writes_the_report_and_resumes(tmp_path):
    out = hqp("benchmark", "--set", "closed_form", "--solvers", "hqpbench-direct,hqpbench-cvxpy-clarabel",
              "-o", str(tmp_path), "--json", "--quiet")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["rows"] == 2 * 18 and {s["solver"] for s in result["summary"]} == {"hqpbench-direct",
                                                                                      "hqpbench-cvxpy-clarabel"}
    for name in ("REPORT.md", "results.csv", "summary.json", "results.jsonl"):
        assert (tmp_path / name).is_file()
    rows = (tmp_path / "results.jsonl").read_text().splitlines()
    again = hqp("benchmark", "--set", "closed_form", "--solvers", "hqpbench-direct,hqpbench-cvxpy-clarabel",
                "-o", str(tmp_path), "--quiet")
    assert again.returncode == 0 and (tmp_path / "results.jsonl").read_text().splitlines() == rows


@pytest.mark.parametrize("args, said", [
    (["--set", "nope"], "no such benchmark set; the shipped sets are adversarial, closed_form, robots, scale"),
    (["--solvers", "hqpbench-direct,nope"], "unknown solver nope"),
    (["--tier", "exact"], "'exact' is not one of"),
    (["--rebuild", "nope"], "the shipped sets"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, said):
    out = hqp("benchmark", *args, "-o", str(tmp_path / "o"), "--quiet")
    assert out.returncode == 2 and said in out.stderr and "Traceback" not in out.stderr, out.stderr


def test_list_names_sets_and_entrants():
    out = hqp("benchmark", "--list")
    assert out.returncode == 0
    assert "set closed_form (version 2026.12): 18 problems" in out.stdout and "solver hqpbench-direct" in out.stdout


def test_rebuild_of_a_shipped_set_is_identical(tmp_path):
    out = hqp("benchmark", "--rebuild", "closed_form", "-o", str(tmp_path / "cf"))
    assert out.returncode == 0 and "identical to the shipped set" in out.stdout, out.stdout + out.stderr


def test_a_recorded_run_becomes_a_set(tmp_path):
    run = hqp("run", "scenario1_prioritized", "--set", "steps=3", "--backend", "direct", "--record-stacks",
              "--quiet", "-o", str(tmp_path / "runs"))
    assert run.returncode == 0, run.stderr
    folder = next((tmp_path / "runs").iterdir())
    out = hqp("benchmark", "--set", "closed_form", "--record", str(folder), "--solvers", "hqpbench-direct",
              "-o", str(tmp_path / "bm"), "--json", "--quiet")
    assert out.returncode == 0, out.stderr
    recorded = [s for s in json.loads(out.stdout)["summary"] if s["set"] == "recorded"]
    assert {s["mode"] for s in recorded} == {"cold", "warm"} and recorded[0]["problems"] == 3


def test_a_run_without_recorded_stacks_is_one_line(tmp_path):
    run = hqp("run", "scenario1_prioritized", "--set", "steps=2", "--backend", "direct", "--quiet",
              "-o", str(tmp_path / "runs"))
    assert run.returncode == 0, run.stderr
    out = hqp("benchmark", "--record", str(next((tmp_path / "runs").iterdir())), "-o", str(tmp_path / "bm"))
    assert out.returncode == 2 and "--record-stacks" in out.stderr and len(out.stderr.strip().splitlines()) == 1
