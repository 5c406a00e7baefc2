"""The README's schema table is the loader's own (it cannot drift), and the defaults it states
are the ones a minimal experiment gets."""

import re
from pathlib import Path

from hqpbench.experiment import load_experiment
from hqpbench.experiment.config import DEFAULTS, task_schemas
from hqpbench.experiment.schema import schema_table

ROOT = Path(__file__).resolve().parents[1]


def test_readme_holds_the_generated_table():
    text = (ROOT / "docs" / "experiments.md").read_text()
    block = re.search(r"<!-- schema:start -->\n(.*?)<!-- schema:end -->", text, re.S)
    assert block is not None and block.group(1) == schema_table()


def test_every_task_key_and_every_default_is_in_the_table():
    table = schema_table()
    for kind, schema in task_schemas().items():
        assert f"| `{kind}` |" in table
        for key in schema:
            assert f"| `{key}` |" in table
    for key in DEFAULTS:
        assert f"`{key}`" in table


def test_a_minimal_file_gets_the_stated_defaults(tmp_path):
    path = tmp_path / "minimal.yaml"
    path.write_text("robot: panda\ndt: 0.01\nsteps: 2\nlevels:\n  - tasks: [{type: posture, gain: 1.0}]\n")
    config = load_experiment(path)
    assert config.name == "minimal" and config.description == DEFAULTS["description"] == ""
    assert config.posture == DEFAULTS["initial_posture"] == "half_sitting"
    assert config.levels[0].rho == DEFAULTS["levels[].rho"] == 0.0 and config.levels[0].name == "level 1"
    assert config.solver == {"backend": DEFAULTS["solver.backend"], "solver": DEFAULTS["solver.solver"],
                             "min_norm": DEFAULTS["solver.min_norm"]}
    assert config.output == {"dir": DEFAULTS["output.dir"]} and config.obstacles == ()
    assert config.levels[0].tasks[0].params["reference"] == task_schemas()["posture"]["reference"][1]
