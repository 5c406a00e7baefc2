"""Builds hqpbench's optional compiled cascade (hqpbench/hqp/_core.pyx with DAQP's C sources,
vendor/daqp). Everything else is in pyproject.toml.

The extension is optional: without a C compiler (or if its build fails for any other reason)
the install goes on without it, and hqpbench runs its pure-Python cascade (``hqpbench
solvers`` says which core is in use). HQPBENCH_NO_COMPILE=1 skips the build on purpose.
"""

import os
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).parent
DAQP = HERE / "vendor" / "daqp"


class OptionalBuildExt(build_ext):
    """build_ext that warns instead of failing: the compiled core only makes hqpbench faster."""

    def run(self):
        try:
            super().run()
        except Exception as exc:  # noqa: BLE001 - no compiler, no headers: go on without it
            self._skipped(exc)

    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as exc:  # noqa: BLE001
            self._skipped(exc)

    @staticmethod
    def _skipped(exc):
        print(f"hqpbench: the compiled core was not built ({exc}); the pure-Python cascade will be used")


def extensions():
    if os.environ.get("HQPBENCH_NO_COMPILE"):
        return []
    try:
        from Cython.Build import cythonize
    except ImportError:
        print("hqpbench: Cython is not installed; the pure-Python cascade will be used")
        return []
    sources = ["hqpbench/hqp/_core.pyx", *sorted(str(p.relative_to(HERE)) for p in (DAQP / "src").glob("*.c"))]
    # DAQP's own flags (its setup.py), so that its answers are the daqp package's
    ext = Extension("hqpbench.hqp._core", sources=sources, include_dirs=[str(DAQP / "include")],
                    extra_compile_args=["-O3", "-fassociative-math", "-fno-signed-zeros", "-fno-trapping-math"])
    try:
        return cythonize([ext], language_level=3, quiet=True)
    except Exception as exc:  # noqa: BLE001 - e.g. scipy's .pxd files missing
        print(f"hqpbench: the compiled core was not generated ({exc}); the pure-Python cascade will be used")
        return []


setup(ext_modules=extensions(), cmdclass={"build_ext": OptionalBuildExt})
