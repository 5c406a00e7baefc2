"""Sweeps and studies on a real Dask cluster: a `dask scheduler` and two `dask worker` processes
on localhost. The results equal the local pool's (series byte for byte, same tables), and a
worker killed mid-sweep loses nothing and counts nothing twice."""

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from study_files import series_bytes, sweep_file
from test_study_tune import _tune_file

from hqpbench.study import load_sweep, load_tune, run_sweep
from hqpbench.study.engine import scheduler_file_address
from hqpbench.study.tune import run_tune

distributed = pytest.importorskip("distributed")
DASK = str(Path(sys.executable).parent / "dask")


class Cluster:
    def __init__(self, folder: Path, workers: int = 2):
        self.file = folder / "scheduler.json"
        self.procs = [subprocess.Popen([DASK, "scheduler", "--scheduler-file", str(self.file), "--host", "127.0.0.1",
                                        "--port", "0", "--dashboard-address", ":0", "--no-show"],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
        self.address = scheduler_file_address(self.file)  # the file is written in place: wait until whole
        for i in range(workers):  # one thread each, no nanny: a killed worker stays dead
            self.procs.append(subprocess.Popen([DASK, "worker", "--scheduler-file", str(self.file), "--nthreads",
                                                "1", "--no-nanny", "--name", f"w{i}", "--no-dashboard"],
                                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        self.client = distributed.Client(self.address, timeout=30)
        self.client.wait_for_workers(workers, timeout=60)

    def close(self):
        self.client.close()
        for p in self.procs[::-1]:
            p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.fixture()
def cluster(tmp_path):
    c = Cluster(tmp_path)
    yield c
    c.close()


def _table(path):
    with open(path / "results.csv") as f:
        return list(csv.DictReader(f))


def _same(a, b, skip=("seconds", "run")):
    return [{k: v for k, v in r.items() if k not in skip} for r in a] == \
           [{k: v for k, v in r.items() if k not in skip} for r in b]


def test_a_sweep_on_the_cluster_equals_the_local_pools(cluster, tmp_path):
    spec = load_sweep(sweep_file(tmp_path, steps=20))
    local = run_sweep(spec, workers=2)
    remote = run_sweep(spec, scheduler=cluster.address)
    manifest = json.loads((remote.path / "manifest.json").read_text())
    assert manifest["engine"]["kind"] == "dask" and manifest["engine"]["workers"] == 2
    a, b = _table(local.path), _table(remote.path)
    assert len(a) == 4 and _same(a, b)
    for ra, rb in zip(a, b):  # the run folders came back whole
        assert series_bytes(local.path / ra["run"]) == series_bytes(remote.path / rb["run"])
    # the variants ran in the cluster's workers, not here (which of the two takes four short
    # variants is the scheduler's choice: on a loaded machine one may take them all)
    ran = {json.loads(line)["pid"] for line in (remote.path / "results.jsonl").read_text().splitlines()}
    assert ran and ran <= set(cluster.client.run(os.getpid).values()) and os.getpid() not in ran


def test_a_study_on_the_cluster_equals_the_local_pools(cluster, tmp_path):
    local = run_tune(load_tune(_tune_file(tmp_path, "local")), workers=2)
    remote = run_tune(load_tune(_tune_file(tmp_path, "remote")), scheduler=cluster.address)
    with open(local.path / "trials.csv") as f, open(remote.path / "trials.csv") as g:
        assert _same(list(csv.DictReader(f)), list(csv.DictReader(g)), skip=("run",))
    assert local.best[0]["params"] == remote.best[0]["params"]


def test_a_worker_killed_mid_sweep_loses_nothing_and_counts_nothing_twice(cluster, tmp_path):
    spec = load_sweep(sweep_file(tmp_path, steps=250, gains=(0.3, 0.4, 0.5), rhos=(0.05, 0.1)))
    pids = cluster.client.run(os.getpid)  # worker address -> pid
    killed = {}

    def kill_a_busy_worker(progress):
        if killed:
            return
        busy = {w: keys for w, keys in cluster.client.processing().items() if keys}
        if not busy:  # between two variants: try again at the next result
            return
        worker, keys = next(iter(busy.items()))
        killed.update(pid=pids[worker], keys=[str(k) for k in keys])
        os.kill(pids[worker], signal.SIGKILL)

    remote = run_sweep(spec, scheduler=cluster.address, on_progress=kill_a_busy_worker)
    assert killed and killed["keys"], "a worker was killed while it ran a variant"
    rows = [json.loads(line) for line in (remote.path / "results.jsonl").read_text().splitlines()]
    ids = [r["id"] for r in rows]
    assert len(ids) == 6 == len(set(ids))  # each variant once
    assert all(r["status"] == "completed" for r in rows)
    lost = [r for r in rows if any(r["id"] in key for key in killed["keys"])]
    assert lost and all(r["pid"] != killed["pid"] for r in lost)  # rerun on the other worker
    local = run_sweep(spec, workers=2)
    assert _same(_table(local.path), _table(remote.path))
    for ra, rb in zip(_table(local.path), _table(remote.path)):
        assert series_bytes(local.path / ra["run"]) == series_bytes(remote.path / rb["run"])
