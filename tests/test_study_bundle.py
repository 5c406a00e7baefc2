"""Self-contained cluster tasks: the client packs every file a variant reads (experiment,
robot URDF and meshes; checked against the URDF's own mesh list), the pack is byte for byte
the same from the same files, and Dask workers that cannot see any of the experiment's paths
(a mount namespace hides the project folder from them) run the sweep to the local pool's table."""

import csv
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pybullet_data
import pytest
import yaml
from run_cli import stop_processes

from hqpbench.study.bundle import make_bundle, materialize
from hqpbench.study.engine import scheduler_file_address

KUKA = Path(pybullet_data.getDataPath()) / "kuka_iiwa"
ROOT = Path(__file__).resolve().parents[1]


def _project(tmp_path: Path) -> tuple[Path, Path]:
    """A user's own folder: the KUKA copied out of pybullet_data, an experiment naming it by an
    absolute path, and a sweep file beside it."""
    project = tmp_path / "project"
    (project / "robots").mkdir(parents=True)
    shutil.copytree(KUKA / "meshes", project / "robots" / "kuka" / "meshes")
    shutil.copy(KUKA / "model.urdf", project / "robots" / "kuka" / "model.urdf")
    doc = yaml.safe_load((ROOT / "experiments" / "corpus" / "kuka_sphere.yaml").read_text())
    doc.update(robot=str(project / "robots" / "kuka" / "model.urdf"), steps=10,
               solver={"backend": "direct"})
    (project / "studies").mkdir()
    experiment = project / "studies" / "kuka.yaml"
    experiment.write_text(yaml.safe_dump(doc))
    sweep = project / "studies" / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({
        "name": "kuka_sweep", "experiment": "kuka.yaml", "parameters": {"levels[0].tasks[0].gain": [1.0, 2.0, 3.0]},
        "metrics": {"reach": {"series": "tasks", "column": "reach", "reduce": "final"},
                    "clear": {"series": "margins", "column": "collision", "reduce": "min"}},
        "output": {"dir": str(tmp_path / "out")}}))
    return experiment, sweep


def _meshes(urdf: Path) -> set[str]:
    names = set(re.findall(r'filename="([^"]+)"', urdf.read_text()))
    return {str((urdf.parent / n).resolve()) for n in names if (urdf.parent / n).is_file()}


def test_the_pack_holds_the_experiment_the_urdf_and_its_meshes(tmp_path):
    experiment, _ = _project(tmp_path)
    bundle = make_bundle(str(experiment))
    root = Path(bundle.root)
    files = {str(root / f) for f in bundle.files}
    urdf = experiment.parent.parent / "robots" / "kuka" / "model.urdf"
    assert files == {str(experiment), str(urdf), *_meshes(urdf)}
    assert len(_meshes(urdf)) >= 7
    assert bundle.rewrites == (("robot", "robots/kuka/model.urdf"),)  # the file names it absolutely
    again = make_bundle(str(experiment))
    assert again.digest == bundle.digest and again.data == bundle.data
    mesh = sorted(_meshes(urdf))[0]
    Path(mesh).write_bytes(Path(mesh).read_bytes() + b"\n")
    assert make_bundle(str(experiment)).digest != bundle.digest


def test_a_pack_unpacks_once_and_refuses_bytes_that_are_not_its_own(tmp_path, monkeypatch):
    experiment, _ = _project(tmp_path)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    bundle = make_bundle(str(experiment))
    with pytest.raises(ValueError, match="do not match their digest"):
        materialize(bundle.digest, bundle.data + b"x")
    here = materialize(bundle.digest, bundle.data)
    assert here == tmp_path / "cache" / "hqpbench" / "bundles" / bundle.digest
    assert sorted(str(p.relative_to(here)) for p in here.rglob("*") if p.is_file()) == sorted(bundle.files)
    assert materialize(bundle.digest, b"") == here  # already there: not unpacked again


def _hidden_workers(tmp_path: Path, project: Path, scheduler_file: Path):
    """Two Dask workers in a mount namespace where ``project`` is an empty folder."""
    script = (f"mount -t tmpfs none {project} && test ! -e {project}/studies && "
              f"exec {sys.executable} -m dask worker --scheduler-file {scheduler_file} --nthreads 1 --nworkers 2 "
              f"--no-dashboard")
    env = {"PATH": "/usr/bin:/bin", "XDG_CACHE_HOME": str(tmp_path / "worker-cache"), "HOME": str(tmp_path),
           # the same OpenBLAS kernel as the local run: the KUKA's rho = 0 posture level has a set
           # without interior, whose value moves with round-off (docs/cascade.md)
           **{k: v for k, v in os.environ.items() if k.startswith("OPENBLAS_")}}
    return subprocess.Popen(["unshare", "--mount", "sh", "-c", script], cwd="/", env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def test_workers_that_see_none_of_the_files_run_the_sweep(tmp_path):
    pytest.importorskip("distributed")
    if shutil.which("unshare") is None or subprocess.run(
            ["unshare", "--mount", "sh", "-c", f"mount -t tmpfs none {tmp_path}"], capture_output=True).returncode:
        pytest.skip("needs a mount namespace (unshare --mount, as root) to hide the files from the workers")
    experiment, sweep = _project(tmp_path)
    info = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--scheduler-file", str(info), "--host",
                               "127.0.0.1", "--port", "0", "--dashboard-address", ":0", "--no-show"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        address = scheduler_file_address(info)  # the file is written in place: wait until whole
        procs.append(_hidden_workers(tmp_path, experiment.parent.parent, info))
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        cli = [sys.executable, "-m", "hqpbench.cli", "sweep", str(sweep), "--quiet", "--json"]
        remote = subprocess.run([*cli, "--scheduler", address], capture_output=True, text=True, timeout=600)
        assert remote.returncode == 0, remote.stderr
        local = subprocess.run([*cli, "--workers", "2"], capture_output=True, text=True, timeout=600)
        assert local.returncode == 0, local.stderr
        tables = []
        for out in (remote, local):
            folder = Path(json.loads(out.stdout)["folder"])
            with open(folder / "results.csv") as f:
                tables.append([{k: v for k, v in r.items() if k not in ("seconds", "run")} for r in csv.DictReader(f)])
        assert [r["status"] for r in tables[0]] == ["completed"] * 3
        assert tables[0] == tables[1]
        cached = list((tmp_path / "worker-cache" / "hqpbench" / "bundles").iterdir())
        assert len(cached) == 1  # one pack, unpacked once on this machine
    finally:
        stop_processes(procs)
