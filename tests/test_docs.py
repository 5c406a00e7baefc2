"""Every command the docs show runs: each ```console block of README.md and docs/*.md is run
as one bash script (its ``$ `` lines, in order) in a fresh folder beside the shipped
experiments and robots, and must exit 0; each ```python block runs too. (The README's two
install commands are the quick start: tests/test_install.py and tests/test_no_extras.py
install and run the package the same ways.)"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"```console\n(.*?)```", re.S)
PYTHON = re.compile(r"```python\n(.*?)```", re.S)


PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def console_blocks():
    for page in PAGES:
        for i, match in enumerate(BLOCK.finditer(page.read_text())):
            commands = [line[2:] for line in match.group(1).splitlines() if line.startswith("$ ")]
            if commands:
                yield pytest.param(commands, id=f"{page.name}[{i}]")


@pytest.mark.parametrize("commands", list(console_blocks()))
def test_every_console_block_of_the_docs_runs(tmp_path, commands):
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}", MPLBACKEND="Agg")
    for shipped in ("experiments", "robots"):  # paths the pages use, as in a checkout
        (tmp_path / shipped).symlink_to(ROOT / shipped)
    script = "set -euo pipefail\n" + "\n".join(commands) + "\n"
    out = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, f"{script}\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    assert "Traceback" not in out.stderr


def test_the_docs_have_commands():
    assert len(list(console_blocks())) >= 1


def python_blocks():
    for page in PAGES:
        for i, match in enumerate(PYTHON.finditer(page.read_text())):
            yield pytest.param(match.group(1), id=f"{page.name}[{i}]")


@pytest.mark.parametrize("code", list(python_blocks()))
def test_every_python_example_of_the_docs_runs(code):
    exec(compile(code, "<docs>", "exec"), {})  # the page's own code: its asserts are the check


def test_the_warm_start_table_is_the_benchmark_file():
    """docs/solver.md shows what `hqpbench bench warm -o docs/data/warm_start.json` wrote."""
    import json

    from hqpbench.bench.warm_start import docs_table

    result = json.loads((ROOT / "docs" / "data" / "warm_start.json").read_text())
    text = (ROOT / "docs" / "solver.md").read_text()
    block = text.split("<!-- warm-start:start -->")[1].split("<!-- warm-start:end -->")[0].strip()
    assert block == docs_table(result)
    assert result["machine"]["date"] and result["machine"]["cpu"]


def _block(page: str, marker: str) -> str:
    text = (ROOT / "docs" / page).read_text()
    return text.split(f"<!-- {marker}:start -->")[1].split(f"<!-- {marker}:end -->")[0].strip()


def test_the_pruning_table_is_the_benchmark_file():
    """docs/studies.md shows what `hqpbench bench prune --json > docs/data/prune.json` wrote."""
    import json

    from hqpbench.bench.prune_bench import docs_table

    result = json.loads((ROOT / "docs" / "data" / "prune.json").read_text())
    assert _block("studies.md", "prune") == docs_table(result)
    assert result["machine"]["date"] and result["runs"]["none"]["trials"] == result["runs"]["median"]["trials"]


def test_the_scale_tables_are_the_benchmark_files():
    """docs/studies.md shows what `hqpbench bench sweep ... --json` wrote into docs/data/sweep_scale_*.json."""
    import json

    from hqpbench.bench.sweep_bench import SCALE_FILES, docs_table

    results = [json.loads((ROOT / "docs" / "data" / name).read_text()) for name in SCALE_FILES]
    assert _block("studies.md", "scale") == docs_table(results)
    for result in results:
        assert all(r["completed"] == r["variants"] for r in result["sweeps"])


SYNOPSIS = re.compile(r"^    hqpbench (.*(?:\n {8,}\[.*)*)", re.M)  # a synopsis and its continuation lines


def synopses():
    for page in PAGES:
        for match in SYNOPSIS.finditer(page.read_text()):
            yield pytest.param(match.group(1), id=f"{page.name}:{match.group(1).split()[0]}")


@pytest.mark.parametrize("text", list(synopses()))
def test_every_synopsis_names_a_command_and_options_it_has(text):
    """The docs' indented synopses are not run (they show choices, not one command), so every
    command and option they name is checked against the command's own --help instead."""
    from click.testing import CliRunner

    from hqpbench.cli import cli

    words = text.split()
    path = [words[0]]
    if words[0] == "bench":
        path.append(words[1])
    shown = CliRunner().invoke(cli, [*path, "--help"], terminal_width=200)
    assert shown.exit_code == 0, f"hqpbench {' '.join(path)}: {shown.output}"
    text = text.split("#")[0]  # a trailing comment says what the command does
    for flag in set(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*|-o)(?![\w-])", text)):
        assert re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", shown.output), \
            f"hqpbench {' '.join(path)} has no {flag} (docs synopsis: {text})"


@pytest.mark.parametrize("page, marker, module, name", [
    ("benchmarks.md", "bench-run", "run_bench", "bench_run.json"),
    ("benchmarks.md", "bench-solver", "solver_bench", "bench_solver.json"),
    ("benchmarks.md", "bench-scaling", "scaling", "bench_scaling.json"),
    ("cascade.md", "bench-corpus", "corpus", "bench_corpus.json"),
    ("cascade.md", "bench-accuracy", "accuracy", "bench_accuracy.json"),
    ("robots.md", "bench-kinematics", "kinematics_bench", "bench_kinematics.json")])
def test_the_benchmark_tables_are_the_benchmark_files(page, marker, module, name):
    """docs/benchmarks.md and docs/cascade.md show what `hqpbench bench ... -o docs/data/NAME`
    wrote, with its date, machine and command."""
    import importlib
    import json

    doc = json.loads((ROOT / "docs" / "data" / name).read_text())
    table = importlib.import_module(f"hqpbench.bench.{module}").docs_table(doc)
    assert _block(page, marker) == table
    assert doc["machine"]["date"] and doc["machine"]["cpu"] and doc["command"].startswith("hqpbench bench ")
    assert f"-o docs/data/{name}" in doc["command"]


def test_the_pool_table_is_the_benchmark_files():
    """docs/studies.md's pool table is what `hqpbench bench sweep --steps N -o docs/data/...` wrote."""
    import json

    from hqpbench.bench.sweep_bench import POOL_FILES, pool_docs_table

    docs = [json.loads((ROOT / "docs" / "data" / name).read_text()) for name in POOL_FILES]
    assert _block("studies.md", "pool") == pool_docs_table(docs)
    for doc, name in zip(docs, POOL_FILES):
        assert f"-o docs/data/{name}" in doc["command"] and doc["machine"]["date"]
        assert all(m["completed"] == doc["result"]["variants"] for m in doc["result"]["modes"].values())


def test_the_can_table_is_the_benchmark_files():
    """docs/can.md's table is what `hqpbench bench can --profile P -o docs/data/bench_can_P.json` wrote."""
    import json

    from hqpbench.bench.can_bench import DOCS_FILES, docs_table

    docs = [json.loads((ROOT / "docs" / "data" / name).read_text()) for name in DOCS_FILES]
    assert _block("can.md", "can-bench") == docs_table(docs)
    for doc, name in zip(docs, DOCS_FILES):
        assert f"-o docs/data/{name}" in doc["command"] and doc["machine"]["date"]


def test_the_lag_sweep_grids_are_the_sweep_file():
    """docs/can.md's grids are what docs/data/sweep_hil_lag.json (a run of the shipped lag sweep)
    holds: every variant of the grid, completed."""
    import json

    from hqpbench.bench import table
    from hqpbench.study import load_sweep

    doc = json.loads((ROOT / "docs" / "data" / "sweep_hil_lag.json").read_text())
    assert _block("can.md", "sweep-hil-lag") == table.grid_report(doc, *table.HIL_LAG_GRID)
    spec = load_sweep(ROOT / "experiments" / "hil" / "sweep_hil_lag.yaml")
    assert sorted(tuple(sorted(r["params"].items())) for r in doc["rows"]) == \
        sorted(tuple(sorted(v.items())) for v in spec.variants)
    assert all(r["status"] == "completed" for r in doc["rows"])
    assert doc["sweep"]["command"] == ["hqpbench", "sweep", "experiments/hil/sweep_hil_lag.yaml"]


def test_the_scenario2_sweep_grids_are_the_sweep_file():
    """docs/studies.md's grids are docs/data/sweep_scenario2.json (`hqpbench export SWEEP --summary`):
    every variant of the shipped sweep, completed."""
    import json

    from hqpbench.bench import table
    from hqpbench.study import load_sweep

    doc = json.loads((ROOT / "docs" / "data" / "sweep_scenario2.json").read_text())
    assert _block("studies.md", "sweep-scenario2") == table.grid_report(doc, *table.SCENARIO2_GRID)
    spec = load_sweep(ROOT / "experiments" / "sweep_scenario2.yaml")
    assert sorted(tuple(sorted(r["params"].items())) for r in doc["rows"]) == \
        sorted(tuple(sorted(v.items())) for v in spec.variants)
    assert all(r["status"] == "completed" for r in doc["rows"]) and doc["sweep"]["command"][:2] == ["hqpbench", "sweep"]


def test_the_scenario2_tuning_table_is_the_tuning_file():
    """docs/studies.md's tuning table is docs/data/tune_scenario2.json, and its best trial is the
    best feasible one of the file's rows, recomputed here from the shipped tuning's constraints."""
    import json

    import yaml

    from hqpbench.bench import table

    doc = json.loads((ROOT / "docs" / "data" / "tune_scenario2.json").read_text())
    shown = _block("studies.md", "tune-scenario2")
    assert shown == table.tuning_report(doc, *table.TUNE_SCENARIO2)
    spec = yaml.safe_load((ROOT / "experiments" / "tune_scenario2.yaml").read_text())
    rows = [r for r in doc["rows"] if r["status"] == "completed"]
    assert len(rows) == spec["trials"] and doc["sweep"]["constraints"] == spec["constraints"]
    ok = [r for r in rows if r["metrics"]["reach"] <= 1e-8 and r["metrics"]["shaky"] <= 1.0]
    best = max(ok, key=lambda r: r["metrics"]["held"])
    assert f"best: trial {best['trial']} |" in shown and f"{len(ok)} feasible" in shown
    first = min(rows, key=lambda r: r["trial"])
    scenario2 = yaml.safe_load((ROOT / "experiments" / "scenario2.yaml").read_text())
    (a, _, v) = scenario2["levels"]  # the experiment's own values
    assert first["params"] == {"levels[0].rho": a["rho"], "levels[0].tasks[0].gain": a["tasks"][0]["gain"],
                               "levels[2].rho": v["rho"], "levels[2].tasks[0].gain": v["tasks"][0]["gain"],
                               "levels[2].tasks[0].epsilon": v["tasks"][0]["epsilon"]}
    stiffness = [t.get("stiffness", 2e-2) for lv in scenario2["levels"] for t in lv["tasks"]
                 if t["type"] == "attractor"]
    assert stiffness == [table.TUNE_SCENARIO2[1][1]]  # the K the report turns P_a into a distance with


def test_the_benchmark_results_are_the_benchmark_file():
    """docs/benchmark.md's results are docs/data/benchmark_summary.json, the summary.json of a
    `hqpbench benchmark` run over every shipped set, with its date, machine and command."""
    import json

    from hqpbench.benchmark.problem import set_names
    from hqpbench.benchmark.report import docs_table

    doc = json.loads((ROOT / "docs" / "data" / "benchmark_summary.json").read_text())
    assert _block("benchmark.md", "benchmark") == docs_table(doc)
    assert doc["machine"]["date"] and doc["machine"]["cpu"]
    assert doc["settings"]["command"].startswith("hqpbench benchmark")
    assert set(doc["settings"]["sets"]) == set(set_names())
    entered = {line["solver"] for line in doc["summary"]}
    assert entered >= {"hqpbench-direct", "hqpbench-cvxpy-daqp", "daqp-h", "weighted"}
