import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "experiments").glob("stack_*.*"))


def run(*args):
    return subprocess.run([sys.executable, "-m", "hqpbench.cli", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)


def test_solve_json_reports_every_level():
    out = run("solve", "experiments/stack_analytic.json", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    np.testing.assert_allclose(data["x"], [1.0, -2.0], atol=1e-5)
    assert [lv["violated"] for lv in data["levels"]] == [[], [0]]
    assert {"name", "value", "slack", "violated", "status"} <= set(data["levels"][1])


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
@pytest.mark.parametrize("backend", ["cvxpy", "direct"])
def test_shipped_examples_solve_with_both_backends(path, backend):
    out = run("solve", str(path), "--json", "--backend", backend)
    assert out.returncode == 0, out.stderr
    assert all(lv["status"].startswith("optimal") for lv in json.loads(out.stdout)["levels"])


@pytest.mark.parametrize("backend, solver", [("direct", "osqp"), ("cvxpy", "OSQP")])
def test_json_output_stays_parseable_with_chatty_solvers(backend, solver):
    out = run("solve", "experiments/stack_analytic.json", "--json", "--backend", backend, "--solver", solver)
    assert out.returncode == 0, out.stderr
    np.testing.assert_allclose(json.loads(out.stdout)["x"], [1.0, -2.0], atol=1e-5)


def test_table_output_and_no_min_norm():
    out = run("solve", "experiments/stack_analytic.json", "--no-min-norm")
    assert out.returncode == 0
    assert "violated rows: [0]" in out.stdout


@pytest.mark.parametrize(
    "args, code, fragment",
    [
        (["solve", "missing.json"], 2, "missing.json: cannot read file"),
        (["solve", "experiments/stack_analytic.json", "--solver", "NOPE"], 4, "installed:"),
        (["solve", "experiments/stack_analytic.json", "--backend", "nope"], 2, "Invalid value"),
    ],
)
def test_bad_input_gives_one_line_and_exit_code(args, code, fragment):
    out = run(*args)
    assert out.returncode == code
    assert fragment in out.stderr
    assert "Traceback" not in out.stderr


def test_infeasible_hard_level_is_impossible_by_design(tmp_path):
    # inequalities are soft at their own level, so contradictory rows are reported, not fatal
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"levels": [{"C": [[1, 0], [-1, 0]], "d": [-1, -1]}]}))
    out = run("solve", str(p), "--json")
    assert out.returncode == 0
    assert json.loads(out.stdout)["levels"][0]["value"] == pytest.approx(2.0, rel=1e-6)


def test_bench_kinematics_prints_medians_of_every_part():
    out = run("bench", "kinematics", "--repeats", "20")
    assert out.returncode == 0, out.stderr
    assert "33 pairs" in out.stdout
    for part in ("set q", "6 frame Jacobians", "CoM + Jacobian", "closest points", "total"):
        line = next(line for line in out.stdout.splitlines() if line.strip().startswith(part))
        assert float(line.split()[-2 if part != "total" else -7]) > 0


@pytest.mark.parametrize("user", [None, "2"])
def test_the_cli_runs_blas_single_threaded_unless_the_user_chose(user):
    # the limit is an environment variable, read when numpy loads OpenBLAS: it only works if
    # the CLI module does not import numpy itself, and it reaches the workers a study starts
    import os

    from hqpbench._blas import THREAD_VARIABLES

    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    if user is not None:
        env["OPENBLAS_NUM_THREADS"] = user
    script = ("import os, sys; import hqpbench.cli as cli; loaded = 'numpy' in sys.modules; "
              "cli.app.single_threaded_unless_set(); import numpy; "
              "from hqpbench._blas import THREAD_VARIABLES as names; print(loaded, [os.environ.get(k) for k in names])")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, env=env,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    expected = ["1", "1", "1"] if user is None else [user, None, None]  # OPENBLAS first
    assert out.stdout.strip() == f"False {expected}"


def test_solve_table_labels_build_and_solve_apart():
    """The table's columns are the report's build_time and solve_time (ms); their sum over the
    levels plus the min-norm step is the printed total."""
    out = run("solve", "experiments/stack_analytic.json")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    header = next(line for line in lines if line.startswith("level"))
    assert header.split()[-4:] == ["build", "ms", "solve", "ms"]
    rows = [line.split() for line in lines[lines.index(header) + 2:] if line and not line.startswith(("total", " "))]
    build = sum(float(r[-2]) for r in rows)
    solve = sum(float(r[-1]) for r in rows)
    total = re.search(r"total ([\d.]+) ms: build .* min-norm step \(([\d.]+) ms\)", out.stdout)
    assert total, out.stdout
    assert float(total.group(1)) == pytest.approx(build + solve + float(total.group(2)), abs=0.01)


def test_plot_writes_beside_the_run_not_into_plots(tmp_path):
    """In a checkout ./plots holds the paper's committed figures: plot must not touch it."""
    from hqpbench.run_folder import RunFolder

    made = subprocess.run([sys.executable, "-m", "hqpbench.cli", "run", "scenario1_prioritized", "--set", "steps=3",
                           "--backend", "direct", "--quiet", "-o", str(tmp_path / "runs")], capture_output=True,
                          text=True, cwd=tmp_path, timeout=300)
    assert made.returncode == 0, made.stderr
    run_dir = Path(re.search(r"run folder: (\S+)", made.stdout).group(1))
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "plot", str(run_dir), "--format", "png"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    written = [Path(line) for line in out.stdout.splitlines()]
    assert written and all(p.parent == run_dir / "figures" and p.is_file() for p in written)
    assert not (tmp_path / "plots").exists()
    RunFolder.open(run_dir).verify()  # still a whole run folder


def test_every_shipped_file_runs_by_the_name_experiments_lists():
    """`experiments --all` lists the studies, ablations and paper values, and each runs by name
    (validate: the same lookup); a misspelt name gets a suggestion."""
    listing = run("experiments", "--all")
    assert listing.returncode == 0, listing.stderr
    names = [line.split()[0] for line in listing.stdout.splitlines()
             if line and not line.endswith(":") and not line.startswith("(")]
    files = {p.stem for p in (ROOT / "experiments").glob("*.yaml") if not p.stem.startswith("stack_")}
    subfolders = ("variants", "paper_values", "hil")
    files |= {p.stem for sub in subfolders for p in (ROOT / "experiments" / sub).glob("*.yaml")}
    assert set(names) == files
    for name in names:
        if name.startswith(("sweep_", "tune_")):
            continue
        out = run("validate", name)
        assert out.returncode == 0, (name, out.stderr)
    typo = run("run", "scenaro2")
    assert typo.returncode == 2 and "did you mean 'scenario2'?" in typo.stderr


def test_export_summary_takes_one_study_folder(tmp_path):
    from click.testing import CliRunner

    from hqpbench.cli import cli

    done = CliRunner().invoke(cli, ["export", str(tmp_path), "--summary", str(tmp_path / "s.json")])
    assert done.exit_code == 2 and "--summary takes one sweep or tuning folder" in done.output
    assert not (tmp_path / "s.json").exists()


def test_the_backend_choices_are_the_registrys_and_load_no_numpy():
    """--backend offers every backend of the registry; the command module imports no numpy
    (it sets the BLAS thread count before numpy loads: with OpenBLAS's threads the 136-variable
    cascade took 2.5x longer on this 2-core machine)."""
    import subprocess
    import sys

    from hqpbench.cli.common import BACKEND_CHOICES
    from hqpbench.hqp.backends import BUILTIN_BACKENDS

    assert BACKEND_CHOICES == BUILTIN_BACKENDS
    out = subprocess.run([sys.executable, "-c", "import sys, hqpbench.cli; print('numpy' in sys.modules)"],
                         capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "False", out.stderr


def test_version_says_which_cascade_core_is_in_use():
    import importlib.util

    from click.testing import CliRunner

    from hqpbench import __version__
    from hqpbench.cli import cli

    built = importlib.util.find_spec("hqpbench.hqp._core") is not None
    out = CliRunner().invoke(cli, ["--version"])
    assert out.exit_code == 0
    first, second = out.output.splitlines()
    assert first == f"hqpbench, version {__version__}"
    assert second.startswith("cascade core: compiled" if built else "cascade core: pure Python")
