"""Plugins through entry points: a package installed with pip beside hqpbench (in a fresh
environment that links this one's packages) adds a task type and a backend, used end to end
from YAML; the run folder records them and is read without them; broken plugins are one line
each and every other command keeps working.

Checked against independent computations: the keep-out constraint holds on the frame's
recorded world positions, and the qpsolvers backend's steps equal the direct backend's."""

import json
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest
import yaml
from run_cli import hqpbench

from hqpbench.run_folder import RunFolder

ROOT = Path(__file__).resolve().parents[1]
PLUGINS = ROOT / "tests" / "plugins"
pytest.importorskip("qpsolvers")

# a floor under the hand, which descends from z = 0.546 m to 0.503 m in these 60 steps
NORMAL, FRAME, FLOOR = [0.0, 0.0, -1.0], "lbr_iiwa_link_7", 0.525


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    """A fresh venv whose only own packages are the two plugins, installed by pip; hqpbench
    and its dependencies come from this environment through a .pth file."""
    tmp = tmp_path_factory.mktemp("plugins")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    # addsitedir, not a bare path: this environment's own .pth files (the editable hqpbench) count too
    (site / "host-environment.pth").write_text(f"import site; site.addsitedir({sysconfig.get_paths()['purelib']!r})\n")
    for plugin in ("hqpbench_keepout", "hqpbench_broken"):
        out = subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index",
                              "-q", str(PLUGINS / plugin)], capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr
    return tmp, python


def _cli(python, *args):
    # from /: hqpbench is found through the environment, not through the working directory
    return hqpbench(*args, python=python, cwd="/")


def _experiment(folder: Path, backend: str, offset: float) -> Path:
    doc = yaml.safe_load((ROOT / "experiments" / "corpus" / "kuka_sphere.yaml").read_text())
    doc.update(name=f"keepout_{backend}", steps=60, solver={"backend": backend}, output={"dir": str(folder / "runs")})
    for level in doc["levels"]:  # regularised (eq. 49): one optimum per level, so backends can be compared
        level["rho"] = 0.1
    doc["constraints"].append({"type": "keep_out", "name": "floor", "frame": FRAME, "normal": NORMAL,
                               "offset": offset, "gain": 20.0})
    path = folder / f"keepout_{backend}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _run(python, path) -> RunFolder:
    out = _cli(python, "run", str(path))
    assert out.returncode == 0, out.stderr
    folder = next(line.split(": ", 1)[1] for line in out.stdout.splitlines() if line.startswith("run folder: "))
    return RunFolder.open(folder)


def test_a_plugins_task_type_and_backend_work_from_yaml(env):
    tmp, python = env
    schema = _cli(python, "schema")
    assert schema.returncode == 0
    assert "| `keep_out` | `name` | text | `keep_out <frame>` |" in schema.stdout
    assert "(plugin: hqpbench-keepout 0.2.0)" in schema.stdout
    solvers = _cli(python, "solvers", "--json")
    rows = {r["backend"]: r for r in json.loads(solvers.stdout)["backends"]}
    assert rows["qpsolvers"]["from"] == "hqpbench-keepout 0.2.0" and "daqp" in rows["qpsolvers"]["solvers"]

    runs = {backend: _run(python, _experiment(tmp, backend, offset=-FLOOR)) for backend in ("direct", "qpsolvers")}
    run = runs["qpsolvers"]
    assert run.status == "completed" and run.steps == 60
    # independent: the frame's recorded world height stays above the floor (within the
    # first-order step's overshoot), and the floor was reached: without it the hand goes lower
    z = run.series("frames")[f"{FRAME}:z"]
    assert z.min() >= FLOOR - 1e-4 and z.min() < FLOOR + 2e-3, z.min()
    assert np.allclose(run.margins["floor"], z - FLOOR, atol=1e-9)  # margin = -(n . p - offset)
    # a second formulation: the qpsolvers backend's steps are the direct backend's
    assert np.allclose(run.qdot.data, runs["direct"].qdot.data, atol=1e-7)
    manifest = run.manifest
    assert {"group": "hqpbench.tasks", "name": "keep_out", "distribution": "hqpbench-keepout",
            "version": "0.2.0"} in manifest["plugins"]
    assert {"group": "hqpbench.backends", "name": "qpsolvers", "distribution": "hqpbench-keepout",
            "version": "0.2.0"} in manifest["plugins"]
    entry = next(t for t in manifest["tasks"] if t["task"] == "floor")
    assert entry["task_type"] == "keep_out" and entry["plugin"]["distribution"] == "hqpbench-keepout"
    scene = json.loads((run.path / "scene.json").read_text())
    assert scene["markers"] == [{"task": "floor", "kind": "plane", "normal": NORMAL, "offset": -FLOOR}]

    # readers never import the plugin: this environment, without it, plots and lists the folder
    plot = subprocess.run([sys.executable, "-m", "hqpbench.cli", "plot", str(run.path)], capture_output=True,
                          text=True, timeout=600)
    assert plot.returncode == 0, plot.stderr
    listing = subprocess.run([sys.executable, "-m", "hqpbench.cli", "runs", str(run.path.parent), "--json"],
                             capture_output=True, text=True, timeout=120)
    assert listing.returncode == 0 and {e["status"] for e in json.loads(listing.stdout)} == {"completed"}


def test_a_plugins_backend_is_chosen_with_backend_on_run_and_solve(env, tmp_path):
    """--backend takes the plugin's backend as it takes hqpbench's own (on main: "'qpsolvers' is
    not one of 'compiled', 'cvxpy', 'daqp-h', 'direct'"): the same steps as the file naming it,
    and `solve` answers the paper's Fig. 3 stack as the direct backend does."""
    _, python = env
    path = _experiment(tmp_path, "direct", -FLOOR)
    out = _cli(python, "run", str(path), "--backend", "qpsolvers", "--quiet")
    assert out.returncode == 0, out.stderr
    chosen = RunFolder.open(Path(out.stdout.split("run folder: ")[1].splitlines()[0]))
    assert chosen.manifest["solver"]["backend"] == "qpsolvers"
    (tmp_path / "named").mkdir()
    named = _run(python, _experiment(tmp_path / "named", "qpsolvers", -FLOOR))
    assert np.array_equal(chosen.qdot.data, named.qdot.data)
    stack = str(ROOT / "experiments" / "stack_fig3.yaml")
    solved = {b: json.loads(_cli(python, "solve", stack, "--backend", b, "--json").stdout)["x"]
              for b in ("qpsolvers", "direct")}
    assert np.allclose(solved["qpsolvers"], solved["direct"], atol=1e-7)
    unknown = _cli(python, "run", str(path), "--backend", "nosuch")
    assert unknown.returncode == 2 and "'qpsolvers'" in unknown.stderr and "'nosuch'" in unknown.stderr


def test_a_plugins_task_gets_the_same_one_line_errors(env, tmp_path):
    _, python = env
    path = _experiment(tmp_path, "direct", -FLOOR)
    doc = yaml.safe_load(path.read_text())
    doc["constraints"][-1]["normall"] = doc["constraints"][-1].pop("normal")
    path.write_text(yaml.safe_dump(doc))
    out = _cli(python, "validate", str(path))
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1, out.stderr
    assert "constraints[2]" in lines[0] and "normall" in lines[0] and "normal" in lines[0], lines[0]
    doc["constraints"][-1]["normal"] = [0, 0, 0]
    del doc["constraints"][-1]["normall"]
    path.write_text(yaml.safe_dump(doc))
    out = _cli(python, "validate", str(path))
    assert out.returncode == 2 and "constraints[2].normal" in out.stderr and "must not be zero" in out.stderr


def test_broken_plugins_are_one_line_each_and_the_rest_works(env):
    tmp, python = env
    schema = _cli(python, "schema")
    assert schema.returncode == 0 and "| `keep_out` |" in schema.stdout and "| `position` |" in schema.stdout
    warnings = [line for line in schema.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 2, schema.stderr  # the task types' only (profiles: hqpbench profiles)
    assert any("'missing_module'" in w and "hqpbench-broken" in w and "does not load" in w for w in warnings)
    assert any("'not_a_task'" in w and "not a subclass of hqpbench.tasks.Task" in w for w in warnings)
    solvers = _cli(python, "solvers")
    assert solvers.returncode == 0 and "qpsolvers" in solvers.stdout
    assert "'future'" in solvers.stderr and "protocol 99" in solvers.stderr
    bad = _cli(python, "run", str(_experiment(tmp, "future", -FLOOR)))
    lines = bad.stderr.strip().splitlines()
    assert bad.returncode == 2 and len(lines) == 1 and "solver.backend" in lines[0], bad.stderr


def test_a_plugins_can_profile_streams_live_and_replays_from_yaml(env, tmp_path):
    """The pairs profile (two joints per frame, tests/plugins): chosen in the experiment's can:
    section it streams the run live, then replays it to its emulator; every command frame in
    the recorded log, decoded here with struct, is the run's trajectory."""
    import struct

    import can as python_can

    from hqpbench.can import JointTrajectory

    _, python = env
    listed = json.loads(_cli(python, "profiles", "--json").stdout)
    rows = {r["profile"]: r for r in listed["profiles"]}
    assert rows["pairs"]["from"] == "hqpbench-keepout 0.2.0" and {"dbc", "fd", "cia402"} <= set(rows)
    assert any("'missing'" in line and "does not load" in line for line in listed["left_out"])
    assert any("'dbc'" in line and "taken" in line for line in listed["left_out"])

    path = _experiment(tmp_path, "direct", -FLOOR)
    doc = yaml.safe_load(path.read_text())
    doc["can"] = {"profile": "pairs", "interface": "virtual", "channel": "pairs-test", "speed": None}
    path.write_text(yaml.safe_dump(doc))
    live = _cli(python, "run", str(path), "--can", "--quiet")
    assert live.returncode == 0, live.stderr
    assert "CAN stream" in live.stdout and "cycles               60" in live.stdout, live.stdout
    folder = next(line.split(": ", 1)[1] for line in live.stdout.splitlines() if line.startswith("run folder: "))

    log = tmp_path / "pairs.log"
    out = _cli(python, "stream", folder, "--fast", "--with-joint-sim", "--log", str(log))
    assert out.returncode == 0, out.stderr
    assert "(profile pairs)" in out.stdout and "pairs emulator" in out.stdout
    assert "answered_cycles      60" in out.stdout and "missing_replies      0" in out.stdout, out.stdout
    traj = JointTrajectory.from_run(folder)
    sent = [m for m in python_can.LogReader(str(log))]
    pairs = [m for m in sent if 0x300 <= m.arbitration_id < 0x380]
    per_step = (len(traj.joints) + 1) // 2
    assert len(pairs) == per_step * traj.steps
    for k in range(traj.steps):
        got = []
        for m in pairs[k * per_step:(k + 1) * per_step]:
            got += [v * 1e-6 for v in struct.unpack("<ii", bytes(m.data))]
        assert np.allclose(got[:len(traj.joints)], traj.positions[k], atol=0.5e-6 + 1e-12)
    refused = _cli(python, "stream", folder, "--fast", "--eds", "x.eds")
    assert refused.returncode == 2 and "not read by the pairs profile" in refused.stderr


def test_a_third_partys_solver_and_a_plugins_backend_enter_the_benchmark(env, tmp_path):
    """The plugin's benchmark entrant (an entry point of hqpbench.benchmark_solvers) and its
    cascade backend (hqpbench.backends, entered as hqpbench-qpsolvers) are listed and scored; the
    entrant's refusals of stacks with inequalities are recorded as failures, and it succeeds on
    the equality-only closed forms."""
    import csv

    _, python = env
    listed = _cli(python, "benchmark", "--list")
    assert "solver keepout-pinv" in listed.stdout and "solver hqpbench-qpsolvers" in listed.stdout, listed.stdout
    out = _cli(python, "benchmark", "--set", "closed_form", "--solvers", "keepout-pinv,hqpbench-qpsolvers",
               "-o", str(tmp_path / "bm"), "--quiet")
    assert out.returncode == 0, out.stderr
    rows = list(csv.DictReader(open(tmp_path / "bm" / "results.csv")))
    pinv = {r["problem"]: r for r in rows if r["solver"] == "keepout-pinv"}
    assert all(pinv[p]["verdict"] == "success" for p in pinv if p.startswith("pinv"))
    assert pinv["fig3"]["status"] == "failed" and "inequalities" in pinv["fig3"]["message"]
    assert pinv["ridge0"]["verdict"] == "different problem"
    assert sum(r["verdict"] == "success" for r in rows if r["solver"] == "hqpbench-qpsolvers") >= 12
