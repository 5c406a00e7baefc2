"""The ``hqpbench`` group, its exit codes and the entry point that maps every error to one
line and a documented exit code (docs/exit-codes.md)."""

from __future__ import annotations

import logging
import sys

import click

from .. import __version__
from .._blas import single_threaded_unless_set
from ..exceptions import (
    CanBusError,
    CanConfigError,
    CanProtocolError,
    HQPBenchError,
    InputFileError,
    InvalidStackError,
    LevelSolveError,
    MissingDependencyError,
    RobotModelError,
    RunFolderError,
    RunPruned,
    SolverNotAvailableError,
    TaskError,
)

log = logging.getLogger(__name__)

#: exit codes: 2 bad input (also click's usage errors), 3 a solve or run failed, 4 missing
#: dependency, 5 CAN interface or bus error, 128 + N stopped by signal N (130 Ctrl-C, 143 SIGTERM,
#: 129 SIGHUP)
EXIT_BAD_INPUT, EXIT_SOLVE_FAILED, EXIT_UNAVAILABLE, EXIT_CAN = 2, 3, 4, 5


def interrupted_code(exc: BaseException) -> int:
    return 128 + getattr(exc, "signum", 2)


def exit_codes() -> dict[type, int]:
    """Every error class of hqpbench and its exit code (docs/exit-codes.md); a class missing
    here is a bug (tests/test_exit_codes.py), never a silent 'missing dependency'."""
    from ..exceptions import DiskFullError, DriveError, PaperRunError, StudyEngineError

    return {InputFileError: EXIT_BAD_INPUT, InvalidStackError: EXIT_BAD_INPUT, RobotModelError: EXIT_BAD_INPUT,
            TaskError: EXIT_BAD_INPUT, RunFolderError: EXIT_BAD_INPUT, CanConfigError: EXIT_BAD_INPUT,
            LevelSolveError: EXIT_SOLVE_FAILED, PaperRunError: EXIT_SOLVE_FAILED,
            StudyEngineError: EXIT_SOLVE_FAILED, CanProtocolError: EXIT_SOLVE_FAILED,
            SolverNotAvailableError: EXIT_UNAVAILABLE, MissingDependencyError: EXIT_UNAVAILABLE,
            CanBusError: EXIT_CAN, DriveError: EXIT_CAN,
            DiskFullError: EXIT_SOLVE_FAILED, RunPruned: EXIT_SOLVE_FAILED}


def _exit_code(exc: HQPBenchError) -> int:
    for cls in type(exc).__mro__:  # the most specific class listed
        code = exit_codes().get(cls)
        if code is not None:
            return code
    log.error("no exit code for %s; exiting 3", type(exc).__name__)
    return EXIT_SOLVE_FAILED


def _version(ctx: click.Context, _param, value: bool) -> None:
    if not value or ctx.resilient_parsing:
        return
    from ..hqp.core import describe  # numpy loads here: after the BLAS threads were set

    click.echo(f"hqpbench, version {__version__}\ncascade core: {describe()}")
    ctx.exit()


@click.group()
@click.option("--version", is_flag=True, expose_value=False, is_eager=True, callback=_version,
              help="Show the version and the cascade core in use, and exit.")
@click.option("-v", "--verbose", count=True, help="Log more (-v info, -vv debug).")
def cli(verbose: int) -> None:
    """Reproducible experiments for prioritized whole-body control."""
    level = logging.WARNING - 10 * min(verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


def main(argv: list[str] | None = None) -> None:
    """Entry point: one clear line and a non-zero exit for every expected error."""
    single_threaded_unless_set()  # before numpy loads: this module imports it only inside commands
    try:
        cli.main(args=argv, prog_name="hqpbench", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("interrupted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except HQPBenchError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(_exit_code(exc))
    except KeyboardInterrupt as exc:
        click.echo("interrupted", err=True)
        sys.exit(interrupted_code(exc))
