"""A cluster that lets no one else in: a TLS scheduler and worker on localhost, certificates
made here by openssl; a sweep with the certificates runs (the same table as the local pool),
a client without them, or with a certificate another CA signed, is refused in one line."""

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from run_cli import hqpbench, stop_processes
from study_files import sweep_file

from hqpbench.study.engine import scheduler_file_address

pytest.importorskip("distributed")
OPENSSL = shutil.which("openssl")
pytestmark = pytest.mark.skipif(OPENSSL is None, reason="openssl makes the test's certificates")
DASK = [sys.executable, "-m", "dask"]


def _certificates(folder: Path, name: str) -> dict:
    """A CA, and one certificate and key it signed (for the scheduler, workers and client alike)."""
    folder.mkdir()

    def run(*args):
        subprocess.run([OPENSSL, *args], check=True, capture_output=True, cwd=folder)

    run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem", "-days", "2",
        "-subj", f"/CN={name} test CA")
    run("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "node.key", "-out", "node.csr", "-subj", "/CN=localhost")
    run("x509", "-req", "-in", "node.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-out",
        "node.pem", "-days", "2")
    return {"ca": folder / "ca.pem", "cert": folder / "node.pem", "key": folder / "node.key"}


def _tls(files):
    return ["--tls-ca-file", str(files["ca"]), "--tls-cert", str(files["cert"]), "--tls-key", str(files["key"])]


@pytest.fixture()
def tls_cluster(tmp_path):
    files = _certificates(tmp_path / "certs", "cluster")
    info = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([*DASK, "scheduler", "--protocol", "tls", "--host", "127.0.0.1", "--port", "0",
                               "--scheduler-file", str(info), "--dashboard-address", ":0", "--no-show", *_tls(files)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    address = scheduler_file_address(info)  # the file is written in place: wait until whole
    procs.append(subprocess.Popen([*DASK, "worker", "--scheduler-file", str(info), "--nthreads", "1", "--nworkers",
                                   "2", "--no-dashboard", *_tls(files)],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    from distributed import Client
    from distributed.security import Security

    with Client(address, timeout=30, security=Security(tls_ca_file=str(files["ca"]), tls_client_cert=str(
            files["cert"]), tls_client_key=str(files["key"]), require_encryption=True)) as client:
        client.wait_for_workers(2, timeout=60)
    yield address, files
    stop_processes(procs)


_cli = hqpbench


def _table(folder):
    with open(Path(folder) / "results.csv") as f:
        return [{k: v for k, v in r.items() if k not in ("seconds", "run")} for r in csv.DictReader(f)]


def test_a_tls_cluster_runs_a_sweep_for_a_client_with_certificates_only(tls_cluster, tmp_path):
    address, files = tls_cluster
    assert address.startswith("tls://")
    path = sweep_file(tmp_path, steps=10)
    ok = _cli("sweep", str(path), "--scheduler", address, "--tls-ca", str(files["ca"]), "--tls-cert",
              str(files["cert"]), "--tls-key", str(files["key"]), "--quiet", "--json")
    assert ok.returncode == 0, ok.stderr
    remote = json.loads(ok.stdout)
    assert remote["counts"] == {"completed": 4}
    local = json.loads(_cli("sweep", str(path), "--workers", "2", "--quiet", "--json").stdout)
    assert _table(remote["folder"]) == _table(local["folder"])

    none = _cli("sweep", str(path), "--scheduler", address, "--quiet")
    lines = none.stderr.strip().splitlines()
    assert none.returncode == 3 and len(lines) == 1, none.stderr
    assert address in lines[0] and "needs TLS certificates" in lines[0]

    other = _certificates(tmp_path / "other", "stranger")  # a client the cluster's CA never signed
    refused = _cli("sweep", str(path), "--scheduler", address, "--tls-ca", str(other["ca"]), "--tls-cert",
                   str(other["cert"]), "--tls-key", str(other["key"]), "--quiet")
    lines = refused.stderr.strip().splitlines()
    assert refused.returncode == 3 and len(lines) == 1, refused.stderr
    assert f"no Dask scheduler answers at {address}" in lines[0]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(
        {Path(remote["folder"]).name, Path(local["folder"]).name})  # the refused ones made no folder


def test_tls_files_without_a_tls_scheduler_are_refused(tmp_path):
    files = _certificates(tmp_path / "certs", "lonely")
    out = _cli("sweep", str(sweep_file(tmp_path, steps=5)), "--tls-ca", str(files["ca"]), "--tls-cert",
               str(files["cert"]), "--tls-key", str(files["key"]), "--quiet")
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 3 and len(lines) == 1 and "--scheduler tls://" in lines[0], out.stderr
    partial = _cli("sweep", str(sweep_file(tmp_path, steps=5)), "--tls-ca", str(files["ca"]), "--quiet")
    assert partial.returncode == 2 and "all three of --tls-ca, --tls-cert and --tls-key" in partial.stderr
