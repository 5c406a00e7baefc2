"""hqpbench as `pip install .` leaves it, without extras: every command runs once on a tiny
input, with no traceback and a documented exit code.

The environment holds exactly the distributions that hqpbench's own requirements pull in
(their closure, read from the installed metadata; extras only where a requirement names
them), linked from this environment: offline, and nothing that only the test extras bring
(msgpack came only with dask, and python-can's udp_multicast needs it)."""

import os
import re
import subprocess
import sys
import sysconfig
from importlib import metadata
from pathlib import Path

import pytest
import yaml
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
EXIT_CODES = {0, 2, 3, 4, 5}  # docs/exit-codes.md


def closure(root: str = "hqpbench") -> dict[str, metadata.Distribution]:
    """Every distribution that installing ``root`` without extras installs, by name."""
    seen: dict[str, tuple[metadata.Distribution, frozenset]] = {}
    todo = [(root, frozenset())]
    while todo:
        name, extras = todo.pop()
        key = canonicalize_name(name)
        if key in seen and extras <= seen[key][1]:
            continue
        dist = metadata.distribution(name)
        extras = extras | (seen[key][1] if key in seen else frozenset())
        seen[key] = (dist, extras)
        for text in dist.requires or []:
            req = Requirement(text)
            environments = [{"extra": e} for e in extras] or [{"extra": ""}]
            if req.marker is not None and not any(req.marker.evaluate(env) for env in environments):
                continue
            todo.append((req.name, frozenset(req.extras)))
    return {key: dist for key, (dist, _) in seen.items()}


def _top_levels(dist: metadata.Distribution) -> set[str]:
    return {f.parts[0] for f in dist.files or () if f.parts and f.parts[0] != ".."}


@pytest.fixture(scope="module")
def bare(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bare")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    here = Path(sysconfig.get_paths()["purelib"])
    dists = closure()
    for key, dist in dists.items():
        if key == "hqpbench":
            continue
        for top in _top_levels(dist):
            source = here / top
            if source.exists() and not (site / top).exists():
                (site / top).symlink_to(source)
    (site / "hqpbench_source.pth").write_text(str(ROOT) + "\n")  # hqpbench itself, from this checkout
    work = tmp / "work"
    work.mkdir()
    return python, work, set(dists)


def _run(bare, *args, timeout=600):
    python, work, _ = bare
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env["MPLBACKEND"] = "Agg"
    return subprocess.run([str(python), "-m", "hqpbench.cli", *args], capture_output=True, text=True, cwd=work,
                          env=env, timeout=timeout)


def _ok(out, code=0):
    assert "Traceback" not in out.stderr + out.stdout, out.stderr[-3000:]
    assert out.returncode in EXIT_CODES
    assert out.returncode == code, f"exit {out.returncode}\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"


def test_the_environment_has_no_test_extra(bare):
    names = bare[2]
    assert "pytest" not in names and "dask" not in names and "distributed" not in names
    assert "msgpack" in names  # a core requirement now, for python-can's udp_multicast


@pytest.fixture(scope="module")
def run_dir(bare):
    out = _run(bare, "run", "scenario1_prioritized", "--set", "steps=6", "--backend", "direct", "--quiet",
               "-o", "runs")
    _ok(out)
    return re.search(r"run folder: (\S+)", out.stdout).group(1)


def _tiny_study(work: Path, kind: str) -> Path:
    text = yaml.safe_load((ROOT / "experiments" / f"{kind}_scenario2.yaml").read_text())
    text["experiment"] = str(ROOT / "experiments" / "scenario2.yaml")
    text["set"] = {"solver.backend": "direct", "steps": 4}
    text["output"] = {"dir": str(work / f"{kind}s")}
    if kind == "sweep":
        text["parameters"] = {"levels[2].tasks[0].gain": {"values": [0.25, 0.5]}}
    else:
        text["trials"], text["batch"] = 2, 1
        text.pop("constraints", None)  # 4 steps meet none of them: exit 3, "no trial met every constraint"
    path = work / f"tiny_{kind}.yaml"
    path.write_text(yaml.safe_dump(text))
    return path


COMMANDS = {
    "validate": ["validate", "scenario2"],
    "solve": ["solve", str(ROOT / "experiments" / "stack_analytic.json")],
    "schema": ["schema"],
    "experiments": ["experiments"],
    "dbc": ["dbc", "-o", "robot.dbc"],
    "eds": ["eds", "-o", "robot.eds"],
    "describe": ["describe", "pybullet_data:xarm/xarm6_robot.urdf", "--samples", "5", "-o", "xarm.yaml"],
    "runs": ["runs", "runs"],
    "export": ["export", "{run}"],
    "plot": ["plot", "{run}", "-o", "figs", "--format", "png"],
    "view": ["view", "{run}", "-o", "view.html"],
    "video": ["video", "{run}", "-o", "run.gif", "--gif", "--quiet"],
    "stream": ["stream", "{run}", "--interface", "virtual", "--fast", "--with-joint-sim"],
    "stream cia402": ["stream", "{run}", "--profile", "cia402", "--interface", "virtual", "--fast",
                      "--with-joint-sim"],
    "joint-sim udp_multicast": ["joint-sim", "--interface", "udp_multicast", "--duration", "0.5"],
    "bench can cia402": ["bench", "can", "--profile", "cia402", "--duration", "0.3", "--rate", "100"],
    "bench can fd": ["bench", "can", "--profile", "fd", "--duration", "0.3", "--rate", "100"],
    "bench run": ["bench", "run", "--steps", "3", "--backend", "direct"],
    "bench solver": ["bench", "solver", "--repeats", "2"],
    "bench kinematics": ["bench", "kinematics", "--repeats", "3"],
    "bench scaling": ["bench", "scaling", "--repeats", "1"],
    "bench sweep": ["bench", "sweep", "--variants", "2", "--steps", "2"],
    "bench sweep at scale": ["bench", "sweep", "--variants", "2,3", "--steps", "2", "--store", "metrics"],
    "bench sweep dask": ["bench", "sweep", "--variants", "2", "--steps", "2", "--scheduler", "local"],
    "bench prune": ["bench", "prune", "--trials", "2", "--set", "steps=3"],
    "solvers": ["solvers"],
    "profiles": ["profiles"],
    "bench warm": ["bench", "warm", "--steps", "1", "--random", "2"],
    "bench corpus": ["bench", "corpus", "--steps", "1", "--random", "2"],
    "bench accuracy": ["bench", "accuracy", "--stacks", "2"],
    "sweep": ["sweep", "{sweep}", "--quiet"],
    "tune": ["tune", "{tune}", "--quiet"],
    "benchmark": ["benchmark", "--set", "closed_form", "-o", "bm", "--quiet"],
}


EXPECTED = {"bench sweep dask": 4}  # Dask is the cluster extra's: a missing dependency, in one line


@pytest.mark.parametrize("name", list(COMMANDS))
def test_every_command_runs_without_extras(bare, run_dir, name):
    work = bare[1]
    fill = {"run": run_dir}
    if name in ("sweep", "tune"):
        fill[name] = str(_tiny_study(work, name))
    args = [a.format(**fill) for a in COMMANDS[name]]
    _ok(_run(bare, *args), code=EXPECTED.get(name, 0))


def test_paper_runs_without_extras(bare):
    """The paper command on the paper's experiments cut to a few steps."""
    work = bare[1]
    folder = work / "paper_experiments"
    folder.mkdir()
    for path in (ROOT / "experiments").glob("scenario*.yaml"):
        data = yaml.safe_load(path.read_text())
        data["steps"] = 5
        data.pop("duration", None)
        (folder / path.name).write_text(yaml.safe_dump(data))
    _ok(_run(bare, "paper", "--experiments", str(folder), "--runs", "paper_runs", "-o", "paper_plots",
             "--format", "png", "--no-videos"))


def test_every_command_is_covered():
    from click.testing import CliRunner

    from hqpbench.cli import cli

    listed = CliRunner().invoke(cli, ["--help"]).output
    commands = set(re.findall(r"^  ([a-z-]+)\s", listed.split("Commands:")[1], re.M))
    bench = set(re.findall(r"^  ([a-z-]+)\s", CliRunner().invoke(cli, ["bench", "--help"]).output.split("Commands:")[1],
                           re.M))
    covered = {c.split()[0] for c in COMMANDS} | {"paper", "run"}  # run: the run_dir fixture
    covered_bench = {c.split()[1] for c in COMMANDS if c.startswith("bench ")}
    assert commands - {"bench"} <= covered, commands - covered
    assert bench <= covered_bench, bench - covered_bench


def test_a_scheduler_without_dask_is_a_missing_dependency(bare):
    """Exit 4, as documented (it was 3: the engine's error was taken for a failed run)."""
    work = bare[1]
    out = _run(bare, "sweep", str(_tiny_study(work, "sweep")), "--scheduler", "tcp://127.0.0.1:1", "--quiet")
    _ok(out, code=4)
    assert "pip install 'hqpbench[cluster]'" in out.stderr
