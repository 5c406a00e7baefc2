"""hqpbench beyond its checkout: a wheel built from the source, installed into a fresh virtual
environment, runs the shipped experiments by name from any folder."""

import json
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOP_SKIP = {".git", ".venv", "runs", "plots", "build", "dist", "hqpbench.egg-info"}  # at the top only
# the compiled core built in place by an editable install: the wheel builds its own
SKIP = shutil.ignore_patterns("__pycache__", ".pytest_cache", ".ruff_cache", "*.so", "_core.c")


def _ignore(folder, names):
    return (TOP_SKIP & set(names) if Path(folder) == ROOT else set()) | SKIP(folder, names)


def _install(tmp, env=None):
    """(wheel, venv, an empty folder): the wheel built from a clean copy of the source, installed
    into a new virtual environment that takes its dependencies from this one."""
    import os

    source = tmp / "source"  # a clean copy: an in-tree build/ could carry stale modules into the wheel
    shutil.copytree(ROOT, source, ignore=_ignore)
    wheels = tmp / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w",
                            str(wheels), str(source)], capture_output=True, text=True, timeout=600,
                           env={**os.environ, **(env or {})})
    assert build.returncode == 0, build.stderr
    (wheel,) = wheels.glob("hqpbench-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    # the dependencies come from this environment (no download); hqpbench itself only from the wheel
    Path(site, "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps",
                              str(wheel)], capture_output=True, text=True, timeout=300)
    assert install.returncode == 0, install.stderr
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    return wheel, venv, elsewhere


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    return _install(tmp_path_factory.mktemp("install"))


@pytest.fixture(scope="module")
def installed_without_compiler(tmp_path_factory):
    """The same install where the C compiler fails (CC=false): the compiled core is optional."""
    return _install(tmp_path_factory.mktemp("install-no-cc"), {"CC": "false", "LDSHARED": "false"})


def test_the_wheel_carries_the_compiled_core_and_uses_it(installed):
    wheel, _, _ = installed
    assert any(name.startswith("hqpbench/hqp/_core") and name.endswith(".so")
               for name in zipfile.ZipFile(wheel).namelist())
    listing = _hqpbench(installed, "solvers", "--json")
    assert listing.returncode == 0, listing.stderr
    assert json.loads(listing.stdout)["core"]["compiled"] is True


def test_without_a_compiler_the_install_succeeds_and_runs_the_python_cascade(installed_without_compiler):
    wheel, _, elsewhere = installed_without_compiler
    assert not any(name.endswith(".so") for name in zipfile.ZipFile(wheel).namelist())
    listing = _hqpbench(installed_without_compiler, "solvers")
    assert listing.returncode == 0, listing.stderr
    assert "cascade core: pure Python" in listing.stdout
    run = _hqpbench(installed_without_compiler, "run", "scenario1_prioritized", "--set", "steps=3", "--backend",
                    "compiled", "--quiet")
    assert run.returncode == 0, run.stderr
    assert "status: completed after 3 of 3 steps" in run.stdout
    assert run.stderr.count("compiled core is not built") == 1  # said once, not every step


def _clean_env() -> dict:
    """This environment without PYTHONPATH: a suite run with PYTHONPATH (a worktree of the
    checkout) would make the installed venv import the checkout instead of the wheel."""
    import os

    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def _hqpbench(installed, *args):
    _, venv, elsewhere = installed
    return subprocess.run([str(venv / "bin" / "hqpbench"), *args], capture_output=True, text=True, cwd=elsewhere,
                          timeout=300, env=_clean_env())


def test_the_wheel_carries_the_robots_and_the_experiments(installed):
    wheel, _, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    for path in (ROOT / "robots").rglob("*"):
        if path.suffix in (".urdf", ".yaml"):
            assert f"hqpbench/_robots/{path.relative_to(ROOT / 'robots').as_posix()}" in names
    for path in [*(ROOT / "experiments").glob("*.yaml"), *(ROOT / "experiments").glob("*/*.yaml")]:
        assert f"hqpbench/_experiments/{path.relative_to(ROOT / 'experiments').as_posix()}" in names
    assert "hqpbench/data/hrp2_standin.dbc" in names
    packages = {p.parent.relative_to(ROOT).as_posix() for p in (ROOT / "hqpbench").rglob("__init__.py")}
    assert all(f"{package}/__init__.py" in names for package in packages)


def test_the_installed_package_is_the_wheels_not_the_checkout(installed):
    _, venv, elsewhere = installed
    out = subprocess.run([str(venv / "bin" / "python"), "-c", "import hqpbench; print(hqpbench.__file__)"],
                         capture_output=True, text=True, cwd=elsewhere, timeout=60, env=_clean_env())
    assert out.stdout.strip().startswith(str(venv)), out.stdout


def test_shipped_experiments_are_listed_and_run_by_name(installed):
    listing = _hqpbench(installed, "experiments")
    assert listing.returncode == 0, listing.stderr
    names = [line.split()[0] for line in listing.stdout.splitlines() if not line.startswith("(")]
    # every experiment file of experiments/, not the stacks, sweeps and tuning studies
    assert names == sorted(p.stem for p in (ROOT / "experiments").glob("*.yaml")
                           if not p.stem.startswith(("stack_", "sweep_", "tune_")))
    run = _hqpbench(installed, "run", "scenario1_prioritized", "--set", "steps=5", "--backend", "direct", "--quiet")
    assert run.returncode == 0, run.stderr
    assert "status: completed after 5 of 5 steps" in run.stdout
    _, _, elsewhere = installed
    (folder,) = (elsewhere / "runs").iterdir()
    assert (folder / "scene.json").is_file()
    unknown = _hqpbench(installed, "run", "scenario9")
    assert unknown.returncode == 2 and "no shipped experiment or study of that name; did you mean" in unknown.stderr


def test_the_installed_viewer_carries_its_libraries(installed):
    """The page is built from the wheel's own copies of three.js, OrbitControls and uPlot."""
    wheel, _, elsewhere = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    for path in (ROOT / "hqpbench" / "view" / "static").iterdir():
        assert f"hqpbench/view/static/{path.name}" in names
    run = _hqpbench(installed, "run", "scenario1_single_level", "--set", "steps=3", "--backend", "direct", "-o",
                    "view-runs", "--quiet")
    assert run.returncode == 0, run.stderr
    (folder,) = (elsewhere / "view-runs").iterdir()
    page = _hqpbench(installed, "view", str(folder), "-o", "page.html")
    assert page.returncode == 0, page.stderr
    text = (elsewhere / "page.html").read_text()
    for name in ("three.min.js", "uPlot.iife.min.js", "viewer.js"):
        assert (ROOT / "hqpbench" / "view" / "static" / name).read_text()[-200:] in text
