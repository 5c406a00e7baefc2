"""Tasks grouped into priority levels -> the ``hqp.Level`` list of one control step."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..hqp import Level
from .base import Task


@dataclass
class TaskLevel:
    """A priority level: its tasks (equalities and inequalities mixed) and rho of eq. (49)."""

    name: str
    tasks: list[Task] = field(default_factory=list)
    rho: float = 0.0


def build_levels(levels: list[TaskLevel], nq: int) -> list[Level]:
    """Stack every task's rows per level at the model's current configuration."""
    out = []
    for level in levels:
        rows = [task.compute() for task in level.tasks]
        A = np.vstack([r.A for r in rows]) if rows else np.zeros((0, nq))
        b = np.concatenate([r.b for r in rows]) if rows else np.zeros(0)
        C = np.vstack([r.C for r in rows]) if rows else np.zeros((0, nq))
        d = np.concatenate([r.d for r in rows]) if rows else np.zeros(0)
        out.append(Level(A=A, b=b, C=C, d=d, name=level.name, rho=level.rho))
    return out
