"""hqpbench sweep: every variant is an ordinary run (the bytes of hqpbench run), the table holds
what the run folders say, a failing variant is recorded and the sweep goes on, --resume reruns
exactly what did not complete, and a signal leaves a consistent folder."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from run_cli import hqpbench
from study_files import SCENARIO1, series_bytes, sweep_file, write

from hqpbench.experiment import load_experiment, run_experiment
from hqpbench.run_folder import RunFolder
from hqpbench.study import load_sweep, run_sweep
from hqpbench.study.metrics import evaluate


def _table(path: Path) -> list[dict]:
    with open(path / "results.csv") as f:
        return list(csv.DictReader(f))


_cli = hqpbench


@pytest.fixture(scope="module")
def inline_and_pool(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    spec = load_sweep(sweep_file(tmp))
    return spec, run_sweep(spec, workers=1), run_sweep(spec, workers=2)


def test_every_variant_is_the_run_hqpbench_run_makes(inline_and_pool, tmp_path):
    spec, inline, _ = inline_and_pool
    rows = _table(inline.path)
    assert len(rows) == 4 and {r["status"] for r in rows} == {"completed"}
    for row in rows:
        values = {p.key: float(row[p.key]) for p in spec.parameters}
        config = load_experiment(SCENARIO1, [*spec.fixed, *values.items()])
        alone = run_experiment(config, tmp_path)  # no cache, a fresh process state: the reference
        assert series_bytes(inline.path / row["run"]) == series_bytes(alone.path)


def test_the_pool_gives_the_same_bytes_and_table_as_one_process(inline_and_pool):
    _, inline, pool = inline_and_pool
    a, b = _table(inline.path), _table(pool.path)
    keep = [k for k in a[0] if k not in ("seconds", "run")]
    assert [{k: r[k] for k in keep} for r in a] == [{k: r[k] for k in keep} for r in b]
    for ra, rb in zip(a, b):
        assert series_bytes(inline.path / ra["run"]) == series_bytes(pool.path / rb["run"])


def test_the_table_holds_what_each_run_folder_says(inline_and_pool):
    spec, _, pool = inline_and_pool
    for row in _table(pool.path):
        run = RunFolder.open(pool.path / row["run"])
        expected = evaluate(run, spec.metrics)
        for name, value in expected.items():
            assert float(row[name]) == value  # written with 17 digits: exact
        assert int(row["steps"]) == run.steps == 20
        # and the metric is the series itself, read independently
        assert float(row["reach"]) == run.tasks["reaching"][-1]


def test_the_sweep_folder_says_what_ran_and_where(inline_and_pool):
    _, _, pool = inline_and_pool
    manifest = json.loads((pool.path / "manifest.json").read_text())
    assert manifest["status"] == "completed" and manifest["counts"] == {"completed": 4}
    assert manifest["engine"] == {"kind": "local", "workers": 2} and manifest["variants"] == 4
    assert manifest["source_digest"] and manifest["packages"]["numpy"]
    assert (pool.path / "sweep.yaml").is_file() and (pool.path / "figures" / "metrics.png").stat().st_size > 1000
    lines = (pool.path / "results.jsonl").read_text().splitlines()
    assert sorted(json.loads(line)["id"] for line in lines) == sorted(r["id"] for r in _table(pool.path))


def test_a_failing_variant_is_recorded_and_the_sweep_goes_on(tmp_path):
    # the second bar position passes through the torso: the experiment is refused when built,
    # in the worker (the file alone is valid), and the other variant runs
    path = write(tmp_path, "bars", {
        "experiment": SCENARIO1, "set": {"steps": 5, "solver.backend": "direct"},
        "parameters": {"obstacles[0].position": [[0.30, 0.0, 1.15], [0.0, 0.0, 1.0]]},
        "metrics": {"reach": {"series": "tasks", "column": "reaching", "reduce": "final"}}})
    out = _cli("sweep", str(path), "--workers", "1", "--quiet")
    assert out.returncode == 3, out.stderr
    folder = Path(out.stdout.split("sweep folder: ")[1].splitlines()[0])
    rows = _table(folder)
    assert [r["status"] for r in rows] == ["completed", "failed"]
    assert "overlaps" in rows[1]["error"] or "closer than d_min" in rows[1]["error"]
    assert json.loads((folder / "manifest.json").read_text())["counts"] == {"completed": 1, "failed": 1}


def test_resume_reruns_exactly_the_variants_without_a_completed_row(tmp_path):
    spec = load_sweep(sweep_file(tmp_path, steps=5))
    first = run_sweep(spec, workers=1)
    log = first.path / "results.jsonl"
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:2]) + "\n" + lines[2][:17])  # as a kill would leave it: a cut line
    before = {p.name for p in (first.path / "runs").glob("*/*")}
    again = run_sweep(spec, workers=1, resume=first.path)
    assert again.skipped == 2 and again.counts == {"completed": 4}
    new = {p.parent.name for p in (first.path / "runs").glob("*/*") if p.name not in before}
    assert new == {json.loads(x)["id"] for x in lines[2:]}  # the two not recorded, nothing else
    nothing = run_sweep(spec, workers=1, resume=first.path)
    assert nothing.skipped == 4


def test_a_changed_parameter_value_is_a_new_variant_on_resume(tmp_path):
    spec = load_sweep(sweep_file(tmp_path, steps=5))
    first = run_sweep(spec, workers=1)
    changed = load_sweep(sweep_file(tmp_path, steps=5, gains=(0.3, 0.4)))
    again = run_sweep(changed, workers=1, resume=first.path)
    assert again.skipped == 2  # gain 0.3 is the same variant; gain 0.4 is new


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_leaves_a_consistent_folder_that_resume_completes(tmp_path, sig):
    path = sweep_file(tmp_path, steps=1500, gains=(0.3, 0.4, 0.5), rhos=(0.1,))
    proc = subprocess.Popen([sys.executable, "-m", "hqpbench.cli", "sweep", str(path), "--workers", "2", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    out_dir = tmp_path / "out"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # wait until the variants are running
        if list(out_dir.glob("*/runs/*/*/heartbeat")):
            break
        time.sleep(0.05)
    time.sleep(0.5)
    os.killpg(proc.pid, sig) if sig == signal.SIGINT else proc.send_signal(sig)  # Ctrl-C reaches the group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, err
    assert "Traceback" not in err and "--resume" in err
    (folder,) = out_dir.iterdir()
    assert f"--resume {folder.resolve()}" in err or f"--resume {folder}" in err  # the folder is named
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    rows = {json.loads(line)["id"]: json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()}
    assert rows and "interrupted" in {r["status"] for r in rows.values()}
    for row in rows.values():  # every recorded variant's folder is whole and says what the table says
        assert RunFolder.open(folder / row["run"]).status == row["status"]
    again = _cli("sweep", str(path), "--workers", "2", "--quiet", "--resume", str(folder))
    assert again.returncode == 0, again.stderr
    final = _table(folder)
    assert [r["status"] for r in final] == ["completed"] * 3


@pytest.mark.parametrize("doc, key, message", [
    ({"parameters": {"levels[9].rho": [0.1]}}, "parameters.levels[9].rho", "no such key"),
    ({"parameters": {"levels[0].rho": [-1.0]}}, "parameters.levels[0].rho", "levels[0].rho"),
    ({"metrics": {"r": {"series": "tasks", "column": "nope", "reduce": "final"}}}, "metrics.r", "no column 'nope'"),
    ({"experiment": "missing.yaml"}, "experiment", "no experiment file"),
    ({"sample": "sobol"}, "sample", "expected one of grid, zip, random, lhs"),
    ({"sample": "random"}, "samples", "needs samples"),
    ({"engine": {"scheduler": "localhost:8786"}}, "engine.scheduler", "tcp://HOST:8786"),
    ({"engine": {"scheduler": "tls://h:1", "tls": {"ca": "ca.pem", "cert": "c.pem", "key": "k.pem"}}},
     "engine.tls.ca", "no such file"),
    ({"engine": {"scheduler": "tls://h:1", "tls": {"ca": "bad.yaml"}}}, "engine.tls", "cert"),
    ({"engine": {"scheduler": "tcp://h:1", "tls": {"ca": "bad.yaml", "cert": "bad.yaml", "key": "bad.yaml"}}},
     "engine.tls", "need a scheduler: tls://"),
    ({"set": {"levels[0].rho": 0.2}}, "set.levels[0].rho", "both set and a parameter"),
])
def test_a_bad_sweep_file_is_one_line_and_exit_2_before_anything_runs(tmp_path, doc, key, message):
    base = {"experiment": SCENARIO1, "parameters": {"levels[0].rho": [0.1, 0.2]},
            "metrics": {"r": {"series": "tasks", "column": "reaching", "reduce": "final"}}}
    path = write(tmp_path, "bad", {**base, **doc})
    out = _cli("sweep", str(path), "--quiet")
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and key in lines[0] and message in lines[0], lines
    assert not (tmp_path / "out").exists()


def test_a_relative_output_dir_is_the_working_directorys_not_the_files(tmp_path):
    """As an experiment's output.dir: a shipped study run by name from an installed package must
    not write beside its file, inside the package."""
    folder = tmp_path / "files"
    folder.mkdir()
    path = sweep_file(folder, steps=5, gains=(0.3,), rhos=(0.1,))
    doc = yaml.safe_load(path.read_text())
    doc["output"] = {"dir": "my-sweeps"}
    path.write_text(yaml.safe_dump(doc))
    work = tmp_path / "work"
    work.mkdir()
    done = _cli("sweep", str(path), "--workers", "1", "--quiet", cwd=work)
    assert done.returncode == 0, done.stderr
    assert len(list((work / "my-sweeps").iterdir())) == 1 and not (folder / "my-sweeps").exists()


def test_a_shipped_sweep_shrinks_from_the_command_line(tmp_path):
    """--set reaches the base experiment of every variant, --samples caps a grid at its first N;
    the folder's sweep.yaml records both, so the folder says what ran."""
    out = _cli("sweep", "sweep_scenario2", "--set", "steps=30", "--samples", "3", "-o", str(tmp_path), "--quiet",
               "--workers", "1")
    assert out.returncode == 0, out.stderr
    (folder,) = tmp_path.iterdir()
    rows = _table(folder)
    assert len(rows) == 3
    recorded = yaml.safe_load((folder / "sweep.yaml").read_text())
    assert recorded["samples"] == 3 and recorded["set"]["steps"] == 30
    # the closing summary: each metric's least and greatest variant, as the table has them
    shaky = {r["id"]: float(r["shaky"]) for r in rows}
    low = min(shaky, key=shaky.get)
    assert f"  shaky: least {shaky[low]:.6g} ({low})" in out.stdout
    for row in rows:
        assert RunFolder.open(folder / row["run"]).steps == 30


def test_sweep_folders_are_read_by_runs_plot_view_and_video(tmp_path):
    out = _cli("sweep", "sweep_scenario2", "--set", "steps=20", "--samples", "2", "-o", str(tmp_path / "sweeps"),
               "--quiet", "--workers", "1")
    assert out.returncode == 0, out.stderr
    (folder,) = (tmp_path / "sweeps").iterdir()
    variants = sorted(p.parent for p in folder.glob("runs/*/*/manifest.json"))
    assert len(variants) == 2
    listing = json.loads(_cli("runs", str(tmp_path / "sweeps"), "--json").stdout)
    assert [(e["kind"], e["status"], e["variants"]) for e in listing] == [("sweep", "completed", 2)]
    for where in (folder, folder / "runs"):  # the study itself, and its runs/ folder
        entries = json.loads(_cli("runs", str(where), "--json").stdout)
        assert sorted(e["path"] for e in entries if e["kind"] == "run") == sorted(map(str, variants))
        assert all(e["status"] == "completed" for e in entries)
    plotted = _cli("plot", str(folder), "--format", "png", "-o", str(tmp_path / "figs"))
    assert plotted.returncode == 0, plotted.stderr
    for run in variants:  # every completed variant's overview, in a folder of its own
        assert (tmp_path / "figs" / run.parent.name / f"overview_{RunFolder.open(run).name}.png").is_file()
    video = _cli("video", str(folder), "--gif", "-o", str(tmp_path / "v.gif"), "--quiet")
    assert video.returncode == 0 and (tmp_path / "v.gif").is_file(), video.stderr
    page = _cli("view", str(folder), "-o", str(tmp_path / "v.html"))
    assert page.returncode == 0 and (tmp_path / "v.html").is_file(), page.stderr


def test_one_writer_per_sweep_folder(tmp_path):
    """A second writer of a folder being written is refused in one line naming the holder, exit 2
    (two resumes together used to run every remaining variant twice); a kill -9 of the holder
    releases the folder, and the resume then completes every variant exactly once."""
    path = sweep_file(tmp_path, steps=3000, gains=(0.3, 0.4, 0.5), rhos=(0.1,))
    proc = subprocess.Popen([sys.executable, "-m", "hqpbench.cli", "sweep", str(path), "--workers", "1", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out_dir = tmp_path / "out"
    deadline = time.monotonic() + 120
    while not list(out_dir.glob("*/runs/*/*/heartbeat")) and time.monotonic() < deadline:
        time.sleep(0.05)
    (folder,) = out_dir.iterdir()
    second = _cli("sweep", str(path), "--resume", str(folder), "--quiet")
    assert second.returncode == 2, second.stdout + second.stderr
    assert f"another process writes this folder (pid {proc.pid} on" in second.stderr
    assert len(second.stderr.strip().splitlines()) == 1
    listing = _cli("runs", str(folder), "--json")  # readers still read it
    assert listing.returncode == 0 and json.loads(listing.stdout)[0]["status"] == "running"
    proc.kill()  # kill -9: the kernel drops the lock
    proc.communicate(timeout=60)
    again = _cli("sweep", str(path), "--resume", str(folder), "--quiet", "--workers", "1")
    assert again.returncode == 0, again.stderr
    rows = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]
    completed = [r["id"] for r in rows if r["status"] == "completed"]
    assert sorted(completed) == sorted(set(completed)) and len(completed) == 3  # each variant once


def test_store_levels_keep_what_they_say_and_readers_follow(tmp_path):
    """full: today's run folders; series: the streams without CSV copies (every reader works,
    `export` writes CSVs equal to full's byte for byte); metrics: the results row, manifest and
    summary only, the same metric values, listed by `runs`, refused by `plot` in one line."""
    folders = {}
    for store in ("full", "series", "metrics"):
        (tmp_path / store).mkdir()
        path = sweep_file(tmp_path / store, steps=30, gains=(0.3, 0.5), rhos=(0.1,))
        out = _cli("sweep", str(path), "--store", store, "--workers", "1", "--quiet")
        assert out.returncode == 0, out.stderr
        (folders[store],) = (tmp_path / store / "out").iterdir()
    runs = {store: sorted(p.parent for p in folder.glob("runs/*/*/manifest.json")) for store, folder in folders.items()}
    assert all(len(r) == 2 for r in runs.values())
    for run in runs["full"]:
        assert (run / "q.csv").is_file() and (run / "series" / "q.bin").is_file()
    for run in runs["series"]:
        assert not list(run.glob("*.csv")) and (run / "series" / "q.bin").is_file()
        RunFolder.open(run).verify()
    exported = _cli("export", str(folders["series"]))
    assert exported.returncode == 0, exported.stderr
    for full, series in zip(runs["full"], runs["series"]):
        for name in ("q", "qdot", "tasks", "margins", "levels"):  # timing is not deterministic
            assert (series / f"{name}.csv").read_bytes() == (full / f"{name}.csv").read_bytes()
        RunFolder.open(series).verify()  # the manifest now lists the CSVs too
    for run in runs["metrics"]:
        assert sorted(p.name for p in run.iterdir()) == ["config.yaml", "manifest.json", "overrides.yaml",
                                                         "summary.json"]
    metric_columns = ["reach", "gaze", "shaky", "steps"]  # study_files.METRICS
    for a, b in zip(_table(folders["full"]), _table(folders["metrics"])):
        assert [a[c] for c in metric_columns] == [b[c] for c in metric_columns]
    listing = json.loads(_cli("runs", str(folders["metrics"]), "--json").stdout)
    assert [e["status"] for e in listing if e["kind"] == "run"] == ["completed", "completed"]
    refused = _cli("plot", str(folders["metrics"]))
    assert refused.returncode == 2 and "store: metrics" in refused.stderr


def test_a_kill_9_of_the_whole_sweep_at_half_of_1000_variants_reruns_only_the_unfinished(tmp_path):
    """kill -9 of the client and its workers (the process group) about half way through 1,000
    variants; --resume then runs exactly the variants without a completed row, counted here
    from the table the kill left, and every variant ends with one completed row."""
    n = 1000
    path = write(tmp_path, "thousand", {
        "experiment": SCENARIO1, "set": {"steps": 2, "solver.backend": "direct"}, "store": "metrics",
        "parameters": {"levels[0].tasks[0].gain": {"range": [0.2, 1.0]}, "levels[0].rho": {"range": [0.01, 0.3]}},
        "sample": "random", "samples": n, "seed": 4,
        "metrics": {"reach": {"series": "tasks", "column": "reaching", "reduce": "final"}}})
    proc = subprocess.Popen([sys.executable, "-m", "hqpbench.cli", "sweep", str(path), "--workers", "2", "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    out_dir = tmp_path / "out"
    deadline = time.monotonic() + 600
    log = None
    while time.monotonic() < deadline:
        logs = list(out_dir.glob("*/results.jsonl"))
        if logs and logs[0].read_bytes().count(b"\n") >= n // 2:
            log = logs[0]
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    assert log is not None, "the sweep did not reach half way"
    before = [json.loads(line) for line in log.read_bytes().split(b"\n")[:-1]]  # a cut last line reruns
    done_before = {r["id"] for r in before if r["status"] == "completed"}
    assert n // 2 <= len(done_before) < n
    folder = log.parent
    again = _cli("sweep", str(path), "--resume", str(folder), "--workers", "2", "--quiet", "--json")
    assert again.returncode == 0, again.stderr
    report = json.loads(again.stdout)
    assert report["skipped"] == len(done_before)
    after = [json.loads(line) for line in log.read_text().splitlines()]
    new = after[len(before):]
    assert len(new) == n - len(done_before)  # only the unfinished ran
    assert not {r["id"] for r in new} & done_before
    completed = [r["id"] for r in after if r["status"] == "completed"]
    assert len(completed) == len(set(completed)) == n
