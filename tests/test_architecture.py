"""The layering of ARCHITECTURE.md, checked on every import in every module's source: at the top,
inside functions, relative or absolute (an import inside a function runs only when called, so
importing the package alone would miss it)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hqpbench"
READERS_MUST_NOT = ("hqpbench.experiment", "hqpbench.robot", "hqpbench.hqp", "hqpbench.tasks", "hqpbench.paper",
                    "hqpbench.illustration_sets", "cvxpy", "daqp", "osqp")
FORBIDDEN = {
    # a numerical library: matrices in, solutions out
    "hqpbench.hqp": ("pybullet", "yaml", "click", "hqpbench.robot", "hqpbench.tasks", "hqpbench.experiment",
                     "hqpbench.run_folder", "hqpbench.plots", "hqpbench.can", "hqpbench.cli", "hqpbench.study"),
    "hqpbench.robot": ("hqpbench.tasks", "hqpbench.hqp", "hqpbench.experiment", "hqpbench.run_folder", "cvxpy"),
    "hqpbench.tasks": ("hqpbench.experiment", "hqpbench.run_folder", "yaml", "click", "hqpbench.study"),
    # the study layer sits above experiments; nothing below it knows of it
    "hqpbench.experiment": ("hqpbench.study", "optuna", "distributed", "dask"),
    # readers of run folders: never re-simulate, reload the robot or solve
    "hqpbench.plots": READERS_MUST_NOT,
    "hqpbench.view": READERS_MUST_NOT,
    "hqpbench.can": READERS_MUST_NOT,
    # sweeps and tuning: variants through run_experiment only, results through run_folder only
    "hqpbench.study": ("hqpbench.robot", "hqpbench.hqp", "hqpbench.tasks", "hqpbench.can", "hqpbench.cli",
                       "hqpbench.paper", "pybullet", "cvxpy", "daqp", "osqp"),
    # the command line parses and prints: no robot, solver, bus or arrays of its own
    "hqpbench.cli": ("pybullet", "cvxpy", "daqp", "osqp", "can", "numpy", "yaml"),
    # the paper's figures: experiments through the library, never the command line
    "hqpbench.paper": ("hqpbench.cli", "pybullet", "cvxpy", "daqp", "osqp", "can"),
    "hqpbench.bench": ("hqpbench.cli",),
    # the HQP benchmark: problems and solvers; robots only to build the robots set
    "hqpbench.benchmark": ("hqpbench.cli", "hqpbench.study", "hqpbench.can", "hqpbench.paper"),
    # hardware-in-the-loop sessions join a robot or a run folder to a CAN profile, below the command line
    "hqpbench.hil": ("hqpbench.cli", "hqpbench.study", "hqpbench.paper", "cvxpy", "daqp", "osqp"),
    # the contract itself: nothing of hqpbench but its exceptions
    "hqpbench.run_folder": ("hqpbench.experiment", "hqpbench.robot", "hqpbench.hqp", "hqpbench.tasks",
                            "hqpbench.plots", "hqpbench.can", "hqpbench.cli", "hqpbench.paper", "pybullet", "cvxpy"),
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Every module a source file imports anywhere, as absolute dotted names."""
    module = _module_name(path)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            names.add(target)
            names.update(f"{target}.{alias.name}" for alias in node.names)  # `from . import robot`
    return names


def _violations(package: str, forbidden) -> list[str]:
    root = PACKAGE.parent.joinpath(*package.split("."))
    files = sorted(root.rglob("*.py")) if root.is_dir() else [root.with_suffix(".py")]
    out = []
    for path in files:
        for name in sorted(imports_of(path)):
            for bad in forbidden:
                if name == bad or name.startswith(bad + "."):
                    out.append(f"{path.relative_to(PACKAGE.parent)} imports {name}")
    return out


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_does_not_import_what_it_must_not(package):
    assert _violations(package, FORBIDDEN[package]) == []


def test_the_checker_sees_imports_inside_functions(tmp_path):
    """A function-level relative import is resolved and caught (the old check missed these)."""
    source = PACKAGE / "plots" / "figures.py"
    names = imports_of(source)
    assert "hqpbench.run_folder.RunFolder" in names and "hqpbench.plots.illustrations" in names
    fake = PACKAGE / "plots" / "_probe_for_test.py"
    fake.write_text("def f():\n    from ..robot import load_robot\n    import cvxpy\n")
    try:
        found = _violations("hqpbench.plots", READERS_MUST_NOT)
    finally:
        fake.unlink()
    assert "hqpbench/plots/_probe_for_test.py imports hqpbench.robot" in found
    assert "hqpbench/plots/_probe_for_test.py imports cvxpy" in found


def test_docs_architecture_states_these_rules():
    """docs/architecture.md's table of what never imports what is this file's FORBIDDEN."""
    import re

    text = (PACKAGE.parent / "docs" / "architecture.md").read_text()
    block = text.split("<!-- forbidden:start -->")[1].split("<!-- forbidden:end -->")[0]
    rows = dict(re.findall(r"^\| `([\w.]+)` \| (.*) \|$", block, re.M))
    assert {k: tuple(re.findall(r"`([\w.]+)`", v)) for k, v in rows.items()} == FORBIDDEN
