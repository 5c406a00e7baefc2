"""A corpus of real stacks and random hard ones, and how each solver configuration does on it.

Real stacks come from short runs of the shipped scenarios (hrp2_standin) and of the corpus
experiments (Panda, KUKA iiwa), recorded with ``record_stacks`` over a grid of rho, gains and
d_min; random stacks add rank-deficient Hessians (fewer rows than variables, rho = 0),
duplicated and conflicting rows. Every stack is solved by each configuration and by the
independent reference (``bench.reference.algorithm1_literal``): failures (no answer even after
the fallbacks), the share of levels a fallback answered, and the worst relative error of the
level values against the reference.
"""

from __future__ import annotations

import itertools
import logging
import tempfile
import time
from dataclasses import dataclass

import numpy as np
from cvxpy.error import SolverError

from ..exceptions import LevelSolveError
from ..experiment import load_experiment, run_experiment
from ..experiment.shipped import experiments_dir
from ..hqp import HierarchicalSolver, Level
from ..run_folder import RunFolder
from .reference import KKT_TOL, KKT_TOL_LAST, algorithm1_literal, algorithm1_polished, kkt_certified, level_cost

log = logging.getLogger(__name__)
CONFIGS = {"cvxpy (DAQP)": {"backend": "cvxpy"}, "direct (daqp)": {"backend": "direct"},
           "compiled (daqp)": {"backend": "compiled"}}
RHOS = (0.0, 1e-3, 0.1)
NO_INTERIOR = 1e-7  # reference.interior_margin below this: the set has no interior a solver can see
#: experiment -> (robot label, [(key path, values)] varied on top of rho)
SOURCES = {
    "scenario1_prioritized.yaml": ("hrp2_standin", [("constraints[1].gain", (0.5, 2.0)),
                                                    ("constraints[1].d_min", (0.005, 0.01))]),
    "scenario2.yaml": ("hrp2_standin", [("levels[0].tasks[0].gain", (0.5, 2.0))]),
    "corpus/panda_sphere.yaml": ("panda", [("constraints[1].gain", (0.5, 5.0)),
                                           ("constraints[1].d_min", (0.01, 0.03))]),
    "corpus/kuka_sphere.yaml": ("kuka_iiwa", [("constraints[1].gain", (0.5, 2.0)),
                                              ("constraints[1].d_min", (0.01, 0.03))]),
}


@dataclass(frozen=True)
class CorpusStack:
    source: str  # robot label, or "random"
    rho: float
    levels: list[Level]


def _levels(entries) -> list[Level]:
    return [Level(A=e["A"], b=e["b"], C=e["C"], d=e["d"], name=e["name"], rho=e["rho"]) for e in entries]


def recorded_stacks(steps: int, every: int = 1, sources=SOURCES, rhos=RHOS) -> list[CorpusStack]:
    """Run every source over the grid (direct backend, ``steps`` steps) and keep every
    ``every``-th recorded stack."""
    out = []
    with tempfile.TemporaryDirectory(prefix="hqpbench-corpus-") as tmp:
        for name, (robot, grid) in sources.items():
            path = experiments_dir() / name
            keys = [key for key, _ in grid]
            for rho, values in itertools.product(rhos, itertools.product(*(v for _, v in grid))):
                config = load_experiment(path, [("steps", steps), *zip(keys, values)])
                overrides = [(f"levels[{i}].rho", rho) for i in range(len(config.data["levels"]))]
                config = load_experiment(path, [("steps", steps), *zip(keys, values), *overrides])
                result = run_experiment(config, out_dir=tmp, backend="direct", record_stacks=True)
                _, steps_levels = RunFolder.open(result.path, verify=False).stacks()
                out += [CorpusStack(robot, rho, _levels(e)) for e in steps_levels[::every]]
    return out


def random_stacks(count: int, seed: int = 0) -> list[CorpusStack]:
    """Stacks with rank-deficient Hessians, duplicated rows and conflicting inequalities."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        n = int(rng.integers(3, 12))
        rho = float(RHOS[i % len(RHOS)])
        levels, previous = [], []
        for k in range(int(rng.integers(2, 5))):
            m_eq = int(rng.integers(0, max(1, n // 2)))  # fewer rows than variables: singular A'A
            m_in = int(rng.integers(1 if not m_eq else 0, 2 * n))
            A, C = rng.standard_normal((m_eq, n)), rng.standard_normal((m_in, n))
            b, d = rng.standard_normal(m_eq), np.abs(rng.standard_normal(m_in)) * rng.choice([0.0, 1.0], m_in)
            if previous and m_in >= 2:
                C[0] = previous[int(rng.integers(len(previous)))]  # a row duplicated from above
                C[1], d[1] = -C[0], -d[0] - 0.5  # and its conflicting mirror
            if m_eq >= 2:
                A[1] = A[0]  # a duplicated equality row
            previous += list(A) + list(C)
            levels.append(Level(A=A, b=b, C=C, d=d, name=f"L{k}", rho=rho))
        out.append(CorpusStack("random", rho, levels))
    return out


def evaluate(stacks: list[CorpusStack], configs=CONFIGS, reference: bool = True) -> dict:
    """Per configuration, per (source, rho): stacks, failures, fallback share, worst error."""
    solvers = {name: HierarchicalSolver(**kw) for name, kw in configs.items()}
    second: dict = {}  # the polished reference's values per stack, computed where consulted
    rows: dict = {}
    references = []
    t_ref = time.perf_counter()
    for stack in stacks:
        values = None
        if reference:
            try:
                _, values, margins = algorithm1_literal(stack.levels, with_margins=True)
                # a level below the first solved in a set without interior: its value (and every
                # value below) moves by O(1) with bounds moved by a solver's tolerance
                values = (values, bool(np.min(margins[1:], initial=np.inf) < NO_INTERIOR))
            except (AssertionError, SolverError):  # its classification or Clarabel can fail on degenerate stacks
                values = None
        references.append(values)
    t_ref = time.perf_counter() - t_ref
    for name, hqp in solvers.items():
        for stack, ref in zip(stacks, references):
            row = rows.setdefault((name, stack.source, stack.rho), {"stacks": 0, "levels": 0, "failures": 0,
                                                                     "fallback_levels": 0, "compared": 0,
                                                                     "above_1e-6": 0, "above_1e-6_no_interior": 0,
                                                                     "settled": 0, "contradicted": 0, "open": 0,
                                                                     "kkt_certified": 0,
                                                                     "no_interior_contradicted": 0,
                                                                     "no_interior_traded": 0,
                                                                     "worst_error": 0.0,
                                                                     "worst_error_with_interior": 0.0,
                                                                     "worst_open": 0.0})
            row["stacks"] += 1
            row["levels"] += len(stack.levels)
            try:
                sol = hqp.solve(stack.levels)
            except LevelSolveError as exc:
                row["failures"] += 1
                log.warning("%s: %s", name, exc)
                continue
            row["fallback_levels"] += sol.fallbacks
            if ref is not None:
                ref, no_interior = ref
                err = max(abs(v - r) / max(1.0, abs(r)) for v, r in zip(sol.values, ref))
                row["compared"] += 1
                row["above_1e-6"] += int(err > 1e-6)
                row["above_1e-6_no_interior"] += int(err > 1e-6 and no_interior)
                row["worst_error"] = max(row["worst_error"], float(err))
                optima = [r.optimum for r in sol.levels]
                verdict = second_opinion(sol.values, stack, second, sol.x, optima) if err > 1e-6 else None
                if no_interior:
                    row["no_interior_contradicted"] += int(verdict == "contradicted")
                    row["no_interior_traded"] += int(verdict == "traded")
                else:
                    row["worst_error_with_interior"] = max(row["worst_error_with_interior"], float(err))
                    row["settled"] += int(verdict == "settled")
                    row["contradicted"] += int(verdict in ("contradicted", "traded"))
                    row["kkt_certified"] += int(verdict == "kkt")
                    if verdict in ("uncertified", "kkt"):
                        row["open"] += 1
                        row["worst_open"] = max(row["worst_open"], float(err))
    return {"stacks": len(stacks), "reference_failures": sum(r is None for r in references) if reference else None,
            "reference_seconds": t_ref,
            "rows": [{"config": c, "source": s, "rho": r, **v} for (c, s, r), v in sorted(rows.items())]}


def second_opinion(values, stack: CorpusStack, cache: dict | None = None, x: np.ndarray | None = None,
                   optima=None) -> str:
    """What the second, polished reference (``reference.algorithm1_polished``) says of level
    values the first reference disagreed with: "settled" (it agrees within 1e-6),
    "contradicted" (it is certified and disagrees too), "traded" (it disagrees, but its point
    is worse than ``x``, the solver's own, on a level above the first one where they differ:
    it gains below only by giving up priority above) or "uncertified" (a level's polish did
    not succeed). Where it is uncertified, "kkt" when the solver's own level ``optima`` pass
    the optimality conditions of Algorithm 1's sets (``reference.kkt_certified``). Computed
    once per stack in ``cache``, and only where it is consulted."""
    cache = {} if cache is None else cache
    key = id(stack)
    if key not in cache:
        cache[key] = algorithm1_polished(stack.levels, min_norm=False)  # the values do not depend on it
    if cache[key] is None:
        return "kkt" if optima is not None and kkt_certified(stack.levels, optima) else "uncertified"
    x_ref, ref = cache[key]
    err = max(abs(v - r) / max(1.0, abs(r)) for v, r in zip(values, ref))
    if err <= 1e-6:
        return "settled"
    return "traded" if x is not None and lexicographically_worse(stack.levels, x_ref, x) else "contradicted"


TIE = 1e-12  # level costs closer than this (relative) count as equal in the lexicographic order


def lexicographically_worse(levels, x_a: np.ndarray, x_b: np.ndarray) -> bool:
    """Whether x_a is worse than x_b in the order strict priority sets: the task costs of the
    levels at each point, compared from the top, the first that differs by more than TIE
    deciding."""
    for level in levels:
        a, b = level_cost(level, x_a), level_cost(level, x_b)
        if abs(a - b) > TIE * max(1.0, abs(b)):
            return a > b
    return False


def format_report(result: dict) -> str:
    lines = [f"stack corpus: {result['stacks']} stacks; the reference failed on "
             f"{result['reference_failures']} (threshold classification), not compared there",
             f"  {'configuration':<15}{'source':<14}{'rho':>7}{'stacks':>8}{'failed':>8}{'fallback %':>12}"
             f"{'worst err':>11}{'> 1e-6':>8}{'no interior':>13}{'(contradicted)':>16}{'(traded)':>10}{'settled':>9}"
             f"{'contradicted':>14}{'open':>6}{'(KKT)':>7}{'worst open':>12}"]
    for row in result["rows"]:
        share = 100.0 * row["fallback_levels"] / max(1, row["levels"])
        lines.append(f"  {row['config']:<15}{row['source']:<14}{row['rho']:>7g}{row['stacks']:>8}{row['failures']:>8}"
                     f"{share:>11.2f}%{row['worst_error']:>11.1e}{row['above_1e-6']:>8}"
                     f"{row['above_1e-6_no_interior']:>13}{row['no_interior_contradicted']:>16}"
                     f"{row['no_interior_traded']:>10}{row['settled']:>9}"
                     f"{row['contradicted']:>14}{row['open']:>6}{row['kkt_certified']:>7}{row['worst_open']:>12.1e}")
    lines.append("  no interior: a level below the first is solved, by the reference, in a set whose interior "
                 f"margin (reference.interior_margin) is below {NO_INTERIOR:g}")
    lines.append("  (contradicted): of those, where the second reference is certified and disagrees with hqpbench; "
                 f"(traded): where it disagrees, but its point is worse than hqpbench's on a level above (by more "
                 f"than {TIE:g} relative), so it gains below only by giving up priority")
    lines.append("  settled, contradicted, open: of the stacks above 1e-6 whose every set has an interior, those where "
                 "the second reference (every QP by OSQP, polished, every polish successful) agrees within 1e-6, "
                 "disagrees too, or cannot certify a level; (KKT): of the open ones, those whose every level optimum "
                 f"passes the optimality conditions of its set within {KKT_TOL:g} ({KKT_TOL_LAST:g} on the last level; "
                 "reference.kkt_certified); "
                 "worst open: the worst error of the open ones")
    return "\n".join(lines)


DOCS_FILE = "bench_corpus.json"  # docs/cascade.md's table


def docs_table(doc: dict) -> str:
    """docs/cascade.md's table from a file ``bench corpus -o`` wrote: a row per source and rho,
    one figure where both configurations agree, "cvxpy / direct" where they differ."""
    from .machine import describe
    from .table import markdown

    result = doc["result"]
    by_key: dict = {}
    for row in result["rows"]:
        by_key.setdefault((row["source"], row["rho"]), {})[row["config"]] = row
    names = list(dict.fromkeys(row["config"] for row in result["rows"]))  # the file's, in its order

    def both(rows, fmt):
        cells = [fmt(rows[n]) if n in rows else "-" for n in names]
        return cells[0] if len(set(cells)) == 1 else " / ".join(cells)

    body = []
    for (source, rho), rows in sorted(by_key.items()):
        first = rows[names[0]]
        body.append([source, f"{rho:g}", str(first["stacks"]), both(rows, lambda r: str(r["failures"])),
                     both(rows, lambda r: f"{r['fallback_levels']} of {r['levels']}"),
                     both(rows, lambda r: f"{r['worst_error']:.1e}"), both(rows, lambda r: str(r["above_1e-6"])),
                     both(rows, lambda r: f"{r['above_1e-6_no_interior']} ({r['no_interior_contradicted']} / "
                                          f"{r['no_interior_traded']})"),
                     both(rows, lambda r: str(r["settled"])), both(rows, lambda r: str(r["contradicted"])),
                     both(rows, lambda r: f"{r['open']}" + (f" ({r['worst_open']:.1e}; {r['kkt_certified']} KKT)"
                                                            if r["open"] else ""))])
    head = ["source", "rho", "stacks", "failures", "levels answered by a fallback", "worst rel. error vs reference",
            "above 1e-6", "no interior (contradicted / traded)", "with interior: settled", "contradicted",
            "open (worst; KKT-certified)"]
    return (markdown(head, body) + f"\n\n{result['stacks']} stacks; the reference failed on "
            f"{result['reference_failures']}, not compared there. Measured {describe(doc['machine'])}: "
            f"`{doc['command']}`; where two figures stand in a cell they are {' / '.join(names)}.")


def run_corpus(steps: int = 40, every: int = 1, random_count: int = 1000) -> dict:
    stacks = recorded_stacks(steps, every) + random_stacks(random_count)
    return evaluate(stacks)


__all__ = ["CorpusStack", "evaluate", "format_report", "lexicographically_worse", "random_stacks",
           "recorded_stacks", "run_corpus", "second_opinion"]
