"""The parameters of a sweep or study: key paths with values or ranges, and their samples.

A parameter is a key path of the experiment (the ``--set`` syntax) with either ``values``
(an explicit list) or a ``range: [lo, hi]`` (``log: true`` for a log scale, ``integer: true``
for integers; ``num`` points when a grid is asked). Samples:

- ``grid``: the product of every parameter's values (a range gives ``num`` points);
- ``zip``: the i-th value of every parameter together (equal lengths);
- ``random``: ``samples`` points drawn uniformly (log-uniformly) with ``seed``;
- ``lhs``: a Latin hypercube of ``samples`` points (scipy's, seeded), so that every
  parameter's range is covered in ``samples`` equal strata.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import InputFileError
from ..experiment.overrides import key_tokens
from ..yamlio import Node, show

SAMPLES = ("grid", "zip", "random", "lhs")
MAX_VARIANTS = 100_000  # a sweep of more is a mistake in the file, not a plan
MAX_NUM = 10_000


@dataclass(frozen=True)
class Parameter:
    key: str  # key path in the experiment, e.g. levels[2].tasks[0].epsilon
    values: tuple | None = None  # explicit values
    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    num: int | None = None  # grid points of a range

    @property
    def is_range(self) -> bool:
        return self.values is None

    def grid(self) -> list:
        if not self.is_range:
            return list(self.values)
        lo, hi, n = self.low, self.high, self.num
        points = np.geomspace(lo, hi, n) if self.log else np.linspace(lo, hi, n)
        return self._cast(points)

    def scale(self, u: np.ndarray) -> list:
        """Points of the range (or values) from numbers u in [0, 1)."""
        if not self.is_range:
            index = np.minimum((u * len(self.values)).astype(int), len(self.values) - 1)
            return [self.values[i] for i in index]
        if self.log:
            points = np.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        elif self.integer:  # every integer of [low, high] equally likely
            points = self.low + np.floor(u * (self.high - self.low + 1))
        else:
            points = self.low + u * (self.high - self.low)
        return self._cast(points)

    def _cast(self, points) -> list:
        return [int(round(p)) for p in points] if self.integer else [float(p) for p in points]


def parameter(key: str, node: Node, need_num: bool) -> Parameter:
    """One parameter from its sweep-file node; ``need_num``: a range needs ``num`` (grid)."""
    try:
        key_tokens(key)
    except InputFileError:
        raise node.error("not a key path of the experiment; write e.g. dt or levels[1].tasks[0].gain") from None
    if isinstance(node.value, list):  # shorthand: key: [v1, v2, ...]
        node = Node({"values": node.value}, node.file, node.key)
    node.mapping(("values", "range", "log", "integer", "num"))
    if node.has("values") == node.has("range"):
        raise node.error("give exactly one of values (a list) or range ([low, high])")
    if node.has("values"):
        values = node["values"].value
        if not isinstance(values, list) or not values:
            raise node["values"].error(f"expected a non-empty list of values, got {show(values)}")
        if len(values) > MAX_NUM:
            raise node["values"].error(f"{len(values)} values; at most {MAX_NUM}")
        for extra in ("log", "integer", "num"):
            if node.has(extra):
                raise node.error(f"{extra} applies to a range only", node.child_key(extra))
        return Parameter(key, tuple(values))
    low, high = node["range"].vector(2)
    log = node.get("log", False).boolean()
    integer = node.get("integer", False).boolean()
    if not low < high:
        raise node["range"].error(f"expected [low, high] with low < high, got {show(node['range'].value)}")
    if log and low <= 0:
        raise node["range"].error(f"a log range needs low > 0, got {low:g}")
    if integer and not (float(low).is_integer() and float(high).is_integer()):
        raise node["range"].error("an integer range needs integer bounds")
    num = None
    if node.has("num"):
        num = int(node["num"].number(2, MAX_NUM, integer=True))
    elif need_num:
        raise node.error("a range in a grid needs num (how many points), or give values", node.child_key("num"))
    return Parameter(key, None, float(low), float(high), log, integer, num)


def parameters(node: Node, need_num: bool) -> tuple[Parameter, ...]:
    entries = node.entries()
    if not entries:
        raise node.error("expected at least one parameter (key path: {values: [...]} or {range: [lo, hi]})")
    return tuple(parameter(key, sub, need_num) for key, sub in entries)


def variants(params: tuple[Parameter, ...], sample: str, samples: int | None, seed: int,
             where: Node) -> list[dict]:
    """The parameter values of every variant, in a fixed order."""
    keys = [p.key for p in params]
    if sample == "grid":
        grids = [_unique(p.grid()) for p in params]
        count = math.prod(len(g) for g in grids)
        if count > MAX_VARIANTS:
            raise where.error(f"the grid has {count} variants; at most {MAX_VARIANTS}")
        return [dict(zip(keys, combo)) for combo in itertools.product(*grids)]
    if sample == "zip":
        grids = [p.grid() for p in params]
        lengths = {p.key: len(g) for p, g in zip(params, grids)}
        if len(set(lengths.values())) != 1:
            raise where.error(f"zip needs equally many values per parameter, got {lengths}")
        return [dict(zip(keys, combo)) for combo in zip(*grids)]
    if samples is None:
        raise where.error(f"sample {sample} needs samples (how many variants)", "samples")
    if sample == "random":
        u = np.random.default_rng(seed).random((samples, len(params)))
    else:
        from scipy.stats import qmc

        u = qmc.LatinHypercube(d=len(params), seed=seed).random(samples)
    columns = [p.scale(u[:, j]) for j, p in enumerate(params)]
    return [dict(zip(keys, row)) for row in zip(*columns)]


def _unique(values: list) -> list:
    out = []
    for v in values:
        if v not in out:
            out.append(v)
    return out
