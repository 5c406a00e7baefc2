"""One exception tree for hqpbench.

Every class also inherits the standard exception a caller would catch anyway
(``ValueError`` for bad input, ``RuntimeError`` for a failed solve), so code that
does not know hqpbench still handles them sensibly.
"""

from __future__ import annotations

from typing import Any


class HQPBenchError(Exception):
    """Base class of every error raised on purpose by hqpbench."""


class InvalidStackError(HQPBenchError, ValueError):
    """A level or a stack is malformed: shapes, NaN/inf, negative rho, empty stack."""


class SolverNotAvailableError(HQPBenchError, ImportError):
    """The requested backend or QP solver is not installed or not known."""


class LevelSolveError(HQPBenchError, RuntimeError):
    """A level QP could not be solved.

    Attributes:
        level_index: Index of the failing level in the stack (0 = highest priority).
        level_name: Name of that level.
        status: The solver's own status, translated to a short string.
        data: The QP of the failing level (dict of numpy arrays), for reproduction.
    """

    def __init__(
        self,
        level_index: int,
        level_name: str,
        status: str,
        solver: str,
        data: dict[str, Any] | None = None,
    ) -> None:
        self.level_index = level_index
        self.level_name = level_name
        self.status = status
        self.solver = solver
        self.data = data or {}
        super().__init__(
            f"level {level_index} ({level_name!r}) could not be solved by {solver}: "
            f"status {status!r}"
        )

    def __reduce__(self):  # pickled by process pools: rebuild from the constructor's arguments
        return type(self), (self.level_index, self.level_name, self.status, self.solver, self.data)


class InputFileError(HQPBenchError, ValueError):
    """A file given by the user is unreadable or does not follow its schema.

    The message names the file, the key path inside it and what would be valid.
    """

    MAX_CHARS = 2000  # a few lines (a list of valid names fits), whatever the input holds

    def __init__(self, path: str, key: str | None, message: str) -> None:
        self.path = path
        self.key = key
        self.message = message
        where = f"{path}: {key}: " if key else f"{path}: "
        text = where + message
        super().__init__(text if len(text) <= self.MAX_CHARS else text[: self.MAX_CHARS - 3] + "...")

    def __reduce__(self):  # pickled by process pools: rebuild from the constructor's arguments
        return type(self), (self.path, self.key, self.message)


class RobotModelError(HQPBenchError, ValueError):
    """A robot query is invalid: an unknown frame, link or joint name (the message lists the
    valid ones), or a configuration of the wrong size, not finite, or outside the limits."""


class TaskError(HQPBenchError, ValueError):
    """A task is misconfigured: a gain out of range, a target of the wrong size, a name unknown."""


class RunFolderError(HQPBenchError, ValueError):
    """A run folder is missing, incomplete or of an unknown format; the message says which file
    is missing and which command makes it."""


class CanProtocolError(HQPBenchError, ValueError):
    """A joint command the DBC refuses (out of range, unmapped joint) or an unreadable DBC."""


class CanConfigError(HQPBenchError, ValueError):
    """A CAN configuration that cannot work: an unreadable DBC, a mapping onto unknown messages or
    signals, two joints on one frame, a joint the robot lacks, a resolution or range that would
    distort the commands. Found before anything is sent; bad input (exit code 2)."""


class CanBusError(HQPBenchError, OSError):
    """A CAN interface or channel that cannot be opened, or a bus error while streaming."""


class MissingDependencyError(HQPBenchError, ImportError):
    """An optional package a command needs is not installed (exit 4)."""


class RunPruned(HQPBenchError, RuntimeError):
    """Raised by a step callback to end a run early as "pruned" (a tuning's trial that cannot
    win); the message says where and why. Not an error of the run: its folder is whole."""


class DiskFullError(RunFolderError, OSError):
    """The run folder's disk is full: the run stops, marked failed."""


class DriveError(CanBusError):
    """A CiA 402 drive refused to start, faulted, or fell silent; names the node and the joint."""


class PaperRunError(HQPBenchError, RuntimeError):
    """An experiment that the paper's figures need did not complete."""


class StudyEngineError(HQPBenchError, RuntimeError):
    """A sweep's engine cannot start or lost its cluster (e.g. no scheduler at the address)."""
