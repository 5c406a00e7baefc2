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


def test_a_plugins_default_name_may_read_its_own_keys_and_a_failing_one_is_one_cell(monkeypatch):
    """docs/plugins.md lets default_name read the task's keys; schema gave it a partial params
    ({"frame": ...} or {}), so a plugin reading its own key took `schema` down for every type."""
    from hqpbench.experiment import schema as schema_module
    from hqpbench.tasks.joint_limit_task import JointLimitTask
    from hqpbench.tasks.keys import Key
    from hqpbench.tasks.registry import TaskType, task_types

    class Plane(JointLimitTask):
        summary = "a frame's point on one side of a plane"
        keys = {"frame": Key("string"), "offset": Key("number", 0.0, "m", "the plane's offset")}

        @staticmethod
        def default_name(params):
            return f"plane {params['frame']} {params['offset']}"

    class Broken(JointLimitTask):
        summary = "a default_name that fails"

        @staticmethod
        def default_name(params):
            raise RuntimeError("a defect of the plugin")

    types = dict(task_types())
    types["plane"] = TaskType("plane", Plane, "plane-plugin", "1.0")
    types["broken"] = TaskType("broken", Broken, "broken-plugin", "1.0")
    monkeypatch.setattr(schema_module, "task_types", lambda: types)
    table = schema_module.schema_table()
    assert "| `plane` | `name` | text | `plane <frame> <offset>` |" in table
    assert "| `broken` | `name` | text | `<broken>` |" in table
    assert "| `joint_limits` | `name` |" in table  # every other type is still there
