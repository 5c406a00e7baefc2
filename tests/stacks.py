"""Seeded random stacks with conflicting levels, dependent rows and infeasible inequalities
(the generator lives in the package, where `hqpbench bench accuracy` uses it too)."""

from hqpbench.bench.accuracy import seeded_stack as random_stack

__all__ = ["random_stack"]
