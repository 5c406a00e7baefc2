"""The layering of ARCHITECTURE.md, checked on what each package really imports."""

import subprocess
import sys

import pytest

FORBIDDEN = {
    "hqpbench.hqp": ("pybullet", "yaml", "click", "hqpbench.robot", "hqpbench.tasks", "hqpbench.experiment"),
    "hqpbench.robot": ("hqpbench.tasks", "hqpbench.hqp", "hqpbench.experiment"),
    "hqpbench.plots": ("hqpbench.experiment",),
    "hqpbench.can": ("hqpbench.hqp", "hqpbench.experiment", "cvxpy"),
}


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_does_not_import_what_it_must_not(package):
    code = f"import sys, {package}; print(' '.join(sorted(sys.modules)))"
    loaded = set(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                timeout=120).stdout.split())
    for name in FORBIDDEN[package]:
        assert name not in loaded, f"{package} imports {name}"
