"""The shipped sets, each built from seeds and shipped experiments, and each problem certified.

- ``closed_form``: the paper's 2-D stacks (Fig. 3, Fig. 4), its analytic case, a box, a
  degenerate vertex (4 active rows in 3 dimensions), equality-only stacks (the recursive
  pseudo-inverse of eq. 7-13) and a regularised least-squares level: answers in closed form.
- ``adversarial``: seeded stacks with dependent rows, conflicting levels and infeasible pairs
  of inequalities (the solver tests' stacks), rank-deficient ones with duplicated and mirrored
  rows (the corpus's), degenerate vertices, each at rho = 0, 0.001 and 0.1.
- ``scale``: 1 to 8 humanoids' worth of variables (34 each), 33 to 1000 collision-like rows,
  2 to 16 levels.
- ``robots``: consecutive control steps of Scenario 1 and 2 (the humanoid) and of the Panda and
  KUKA corpus experiments, in order (a sequence: warm starts are timed as a loop uses them).

A problem's reference is Algorithm 1 as printed (``bench.reference``, Clarabel), certified by
the optimality conditions of its sets (``reference.kkt_certified``: 1e-12 on the levels that
hand a set down, 1e-9 on the last). Failing that, the same candidate re-solved exactly on the
active set it found; then the polished OSQP formulation's; then hqpbench's direct backend's
answer, each certified by the same conditions (they judge a point, whoever computed it; the
index says which candidate). Failing all, both formulations agreeing to 1e-9 is the
certificate; else the problem is tagged ``uncertified`` and left out of accuracy scores.
"""

from __future__ import annotations

import logging
import math
import warnings

import numpy as np

from ..hqp import Level
from .problem import Problem

log = logging.getLogger(__name__)
VERSION = "2026.12"
RHOS = (0.0, 1e-3, 0.1)
AGREE = 1e-9


def _relative(a, b) -> float:
    return max((abs(x - y) / max(1.0, abs(y)) for x, y in zip(a, b)), default=0.0)


ACTIVE = 1e-7  # relative room under which a row counts as active (the references' own threshold)


def _sets_above(levels, optima, n):
    """(E, e, G, g) of Algorithm 1 handed to the level below the given optima."""
    from ..bench.reference import _handed_down

    E, e, G, g = np.zeros((0, n)), np.zeros(0), np.zeros((0, n)), np.zeros(0)
    for lv, x in zip(levels, optima):
        E_k, e_k, G_k, g_k = _handed_down(lv, np.asarray(x), ACTIVE)
        E, e, G, g = np.vstack([E, E_k]), np.concatenate([e, e_k]), np.vstack([G, G_k]), np.concatenate([g, g_k])
    return E, e, G, g


def _active_set_solve(H, q, E, e, G, g, x):
    """min x'Hx + 2q'x s.t. E x = e and the rows of G active at ``x`` held as equalities: the
    KKT system solved by least squares (a polish of an interior point, as OSQP's is)."""
    active = g - G @ x <= ACTIVE * np.maximum(1.0, np.abs(g))
    M, m = np.vstack([E, G[active]]), np.concatenate([e, g[active]])
    n, k = H.shape[0], M.shape[0]
    K = np.block([[2.0 * H, M.T], [M, np.zeros((k, k))]])
    start = np.concatenate([x, np.zeros(k)])
    # the least correction of x (a singular H leaves a whole face optimal: stay where x is)
    step = np.linalg.lstsq(K, np.concatenate([-2.0 * q, m]) - K @ start, rcond=1e-13)[0]
    return x + step[:n]


def active_set_polish(levels, optima, x_final):
    """Each level's optimum and the final min-norm point re-solved on the active set the
    interior point found (each level in the sets the polished levels above hand down)."""
    out = []
    from ..bench.reference import MET, level_cost

    for k, (lv, x) in enumerate(zip(levels, optima)):
        if lv.rho == 0.0 and level_cost(lv, x) <= MET:  # every row met: any such point is optimal
            out.append(np.asarray(x, dtype=float))
            continue
        E, e, G, g = _sets_above(levels[:k], out, len(x))
        violated = lv.C @ x > lv.d + ACTIVE * np.maximum(1.0, np.abs(lv.d))
        A = np.vstack([lv.A, lv.C[violated]])
        b = np.concatenate([lv.b, lv.d[violated]])
        H = A.T @ A + lv.rho**2 * np.eye(len(x))
        out.append(_active_set_solve(H, -A.T @ b, E, e, G, g, np.asarray(x)))
    n = len(x_final)
    E, e, G, g = _sets_above(levels, out, n)
    return np.array(out), _active_set_solve(np.eye(n), np.zeros(n), E, e, G, g, np.asarray(x_final))


def _failed_condition(levels, optima) -> str:
    """Which condition a candidate's optima fail first, and by how much (``kkt_gaps``' limits)."""
    from ..bench.reference import KKT_TOL, KKT_TOL_LAST, kkt_gaps

    gaps = kkt_gaps(levels, optima)
    for k, (stationarity, infeasibility) in enumerate(gaps):
        limit = KKT_TOL_LAST if k == len(gaps) - 1 else KKT_TOL
        name = levels[k].name or f"level {k}"
        if stationarity > limit:
            return f"level {k} ({name}): stationarity {stationarity:.2g} > {limit:g}"
        if infeasibility > limit:
            return f"level {k} ({name}): infeasibility {infeasibility:.2g} > {limit:g}"
    return "passes"


def certify(name: str, levels, source: str, tags=(), **where) -> Problem:
    """The problem with its reference and the strongest certificate found; without one,
    ``facts["candidates"]`` says which condition each candidate failed, by how much."""
    from cvxpy.error import SolverError

    from ..bench.reference import algorithm1_literal, algorithm1_polished, kkt_certified, kkt_gaps

    levels = tuple(levels)
    facts: dict = {}
    tried: dict = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            x, values, optima = algorithm1_literal(levels, with_optima=True)
        except (AssertionError, SolverError) as exc:
            x = values = optima = None
            facts["literal"] = f"failed: {exc}"
            tried["Algorithm 1 (Clarabel)"] = f"failed: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
        if x is not None and kkt_certified(levels, optima):
            facts["kkt_gaps"], facts["candidate"] = _worst(kkt_gaps(levels, optima)), "Algorithm 1 (Clarabel)"
            return Problem(name, levels, x, values, optima, "kkt", source, tuple(tags), **where, facts=facts)
        if x is not None:  # the same classification, solved exactly on its active set
            from ..bench.reference import level_cost

            tried["Algorithm 1 (Clarabel)"] = _failed_condition(levels, optima)
            p_optima, p_x = active_set_polish(levels, optima, x)
            if kkt_certified(levels, p_optima):
                facts["kkt_gaps"], facts["candidate"] = _worst(kkt_gaps(levels, p_optima)), "active set"
                p_values = np.array([level_cost(lv, o) for lv, o in zip(levels, p_optima)])
                return Problem(name, levels, p_x, p_values, p_optima, "kkt", source, tuple(tags), **where,
                               facts=facts)
            tried["active set"] = _failed_condition(levels, p_optima)
        polished = algorithm1_polished(levels, with_optima=True)
    if polished is not None and kkt_certified(levels, polished[2]):
        facts["kkt_gaps"], facts["candidate"] = _worst(kkt_gaps(levels, polished[2])), "OSQP polished"
        return Problem(name, levels, *polished, "kkt", source, tuple(tags), **where, facts=facts)
    tried["OSQP polished"] = "failed (no polished answer)" if polished is None else _failed_condition(levels,
                                                                                                     polished[2])
    candidate = _direct_candidate(levels)  # a third candidate; the conditions, not its source, certify it
    if candidate is not None and kkt_certified(levels, candidate[2]):
        facts["kkt_gaps"], facts["candidate"] = _worst(kkt_gaps(levels, candidate[2])), "hqpbench direct"
        return Problem(name, levels, *candidate, "kkt", source, tuple(tags), **where, facts=facts)
    tried["hqpbench direct"] = "failed (LevelSolveError)" if candidate is None else _failed_condition(levels,
                                                                                                     candidate[2])
    facts["candidates"] = tried
    if x is not None and polished is not None and _relative(polished[1], values) <= AGREE:
        facts["agree"] = _relative(polished[1], values)
        return Problem(name, levels, x, values, optima, "two formulations", source, tuple(tags), **where,
                       facts=facts)
    facts["why"] = "no certificate: " + ("the references disagree" if x is not None and polished is not None
                                         else "a reference failed")
    return Problem(name, levels, x, values, optima, "none", source, (*tags, "uncertified"), **where, facts=facts)


def _direct_candidate(levels):
    """(x, values, optima) of hqpbench's direct backend, or None when it fails."""
    from ..exceptions import LevelSolveError
    from ..hqp import HierarchicalSolver

    try:
        sol = HierarchicalSolver(backend="direct").solve(list(levels))
    except LevelSolveError:
        return None
    return np.asarray(sol.x), np.asarray(sol.values), np.array([r.optimum for r in sol.levels])


def _worst(gaps) -> float:
    return float(max((max(s, f) for s, f in gaps), default=0.0))


def _closed(name, levels, x, values, tags=()) -> Problem:
    """rho = 0 and min-norm: the final point lies in every level's optimal set, so it is each
    level's optimum as well."""
    x = np.asarray(x, dtype=float)
    return Problem(name, tuple(levels), x, np.asarray(values, dtype=float), np.tile(x, (len(levels), 1)),
                   "closed form", "closed form", tuple(tags))


def closed_form() -> list[Problem]:
    out = []
    s = math.sqrt(0.5)
    out.append(_closed("fig3", [Level(A=[[0, 1]], b=[0], name="y = 0"),
                                Level(C=[[0, -1], [-s, -s], [1, 0]], d=[-1, -s, 2], name="P2")],
                       [1, 0], [0, 1], ("paper", "conflict")))
    out.append(_closed("fig4", [Level(C=[[-1, 0], [0, -1]], d=[-1, 0], name="x >= 1, y >= 0"),
                                Level(A=[[1, 0]], b=[0], name="x = 0")], [1, 0], [0, 1], ("paper",)))
    out.append(_closed("analytic", [Level(A=[[1, 0]], b=[1], name="x1 = 1"),
                                    Level(A=[[1, 1]], b=[0], C=[[0, 1]], d=[-3], name="x1+x2=0, x2<=-3")],
                       [1, -2], [0, 2], ("paper",)))
    rng = np.random.default_rng(20111)
    for i in range(4):  # a box x <= 1 above a target t: x = min(t, 1)
        n = int(rng.integers(2, 9))
        t = rng.uniform(-2, 2, n)
        x = np.minimum(t, 1.0)
        out.append(_closed(f"box{i}", [Level(C=np.eye(n), d=np.ones(n), name="x <= 1"),
                                       Level(A=np.eye(n), b=t, name="x = t")], x, [0, float(np.sum((t - x) ** 2))],
                           ("box",)))
    for i in range(3):  # a degenerate vertex: 4 rows active at p in 3-D, the target straight above it
        p = rng.uniform(-1, 1, 3)
        normals = np.array([[1, 0, 1], [-1, 0, 1], [0, 1, 1], [0, -1, 1]], dtype=float) / math.sqrt(2)
        h = float(rng.uniform(0.5, 2.0))
        out.append(_closed(f"vertex{i}", [Level(C=normals, d=normals @ p, name="pyramid"),
                                          Level(A=np.eye(3), b=p + [0, 0, h], name="above the apex")], p, [0, h * h],
                           ("degenerate",)))
    from ..bench.reference import pinv_cascade

    for i in range(6):  # equality-only stacks, some rows dependent: the recursive pseudo-inverse
        n = int(rng.integers(3, 10))
        levels, rows = [], []
        for k in range(int(rng.integers(2, 5))):
            m = int(rng.integers(1, max(2, n // 2) + 1))
            A = rng.standard_normal((m, n))
            if rows and i % 2:
                A[0] = rng.standard_normal(len(rows)) @ np.array(rows)  # dependent on the rows above
            rows += list(A)
            levels.append(Level(A=A, b=rng.standard_normal(m), name=f"E{k}"))
        x = pinv_cascade(levels)
        values = [float(np.sum((lv.A @ x - lv.b) ** 2)) for lv in levels]
        out.append(_closed(f"pinv{i}", levels, x, values, ("equality", "dependent" if i % 2 else "independent")))
    for i, rho in enumerate((0.1, 1.0)):  # one regularised level: x_1 = (A'A + rho^2 I)^-1 A'b, then min-norm
        A = rng.standard_normal((2, 4))
        b = rng.standard_normal(2)
        x1 = np.linalg.solve(A.T @ A + rho**2 * np.eye(4), A.T @ b)
        x = np.linalg.pinv(A) @ (A @ x1)  # the least-norm point with A x = A x_1
        out.append(Problem(f"ridge{i}", (Level(A=A, b=b, rho=rho, name="ridge"),), x,
                           np.array([float(np.sum((A @ x1 - b) ** 2))]), x1[None, :], "closed form", "closed form",
                           ("regularised",)))
    return out


def adversarial(per_kind: int = 12) -> list[Problem]:
    from ..bench.accuracy import seeded_stack
    from ..bench.corpus import random_stacks

    out = []
    for rho in RHOS:
        for seed in range(per_kind):
            levels = seeded_stack(seed, rho=rho)
            out.append(certify(f"seeded{seed:02d}_rho{rho:g}", levels, "seeded", ("dependent", "conflict",
                                                                                  "infeasible", f"rho={rho:g}")))
    for stack in random_stacks(3 * per_kind, seed=7):
        i = sum(p.source == "corpus-random" for p in out)
        out.append(certify(f"deficient{i:02d}_rho{stack.rho:g}", stack.levels, "corpus-random",
                           ("rank-deficient", "duplicated", "mirrored", f"rho={stack.rho:g}")))
    rng = np.random.default_rng(3)
    normals = np.array([[1, 0, 1], [-1, 0, 1], [0, 1, 1], [0, -1, 1]], dtype=float) / math.sqrt(2)
    for rho in RHOS:
        for i in range(4):
            p = rng.uniform(-1, 1, 3)
            target = p + rng.normal(0, 0.05, 3) + [0, 0, 1]
            levels = [Level(C=normals, d=normals @ p, name="pyramid", rho=rho),
                      Level(A=np.eye(3), b=target, name="near the apex", rho=rho)]
            out.append(certify(f"vertex{i}_rho{rho:g}", levels, "vertex", ("degenerate", f"rho={rho:g}")))
    return out


SCALE = ((34, 33, 2), (34, 100, 4), (68, 330, 8), (136, 1000, 4), (272, 330, 16), (272, 1000, 2))


def scale(sizes=SCALE) -> list[Problem]:
    """A humanoid-like stack per (n, collision rows, levels): joint bounds on top, collision-like
    rows (unit directions, room d >= 0) spread over the levels below with a few task rows each."""
    out = []
    for n, m, p in sizes:
        rng = np.random.default_rng(n * 100000 + m * 100 + p)
        levels = [Level(C=np.vstack([np.eye(n), -np.eye(n)]), d=np.ones(2 * n), name="bounds", rho=0.0)]
        split = np.array_split(np.arange(m), p - 1)
        for k, rows in enumerate(split):
            C = rng.standard_normal((len(rows), n))
            C /= np.linalg.norm(C, axis=1, keepdims=True)
            tasks = int(rng.integers(3, 7))
            levels.append(Level(A=rng.standard_normal((tasks, n)), b=rng.standard_normal(tasks),
                                C=C, d=np.abs(rng.normal(0.0, 0.3, len(rows))) - 0.05,
                                name=f"L{k + 1}", rho=0.0 if k % 2 == 0 else 1e-3))
        out.append(certify(f"n{n}_m{m}_p{p}", levels, "scale", (f"n={n}", f"rows={m}", f"levels={p}")))
    return out


ROBOTS = {"scenario1": "scenario1_prioritized.yaml", "scenario2": "scenario2.yaml",
          "panda": "corpus/panda_sphere.yaml", "kuka": "corpus/kuka_sphere.yaml"}


def robots(steps: int = 40) -> list[Problem]:
    """``steps`` consecutive control steps of each shipped source, recorded by a direct run."""
    import tempfile

    from ..bench.corpus import _levels
    from ..experiment import load_experiment, run_experiment
    from ..experiment.shipped import experiments_dir
    from ..run_folder import RunFolder

    out = []
    with tempfile.TemporaryDirectory(prefix="hqpbench-sets-") as tmp:
        for label, name in ROBOTS.items():
            config = load_experiment(experiments_dir() / name, [("steps", steps)])
            result = run_experiment(config, out_dir=tmp, backend="direct", record_stacks=True)
            _, stacks = RunFolder.open(result.path, verify=False).stacks()
            for k, entries in enumerate(stacks[:steps]):
                out.append(certify(f"{label}_{k:03d}", _levels(entries), label, (label, "sequence"), sequence=label,
                                   step=k))
    return out


BUILDERS = {"closed_form": closed_form, "adversarial": adversarial, "scale": scale, "robots": robots}


def recorded(run_dir) -> list[Problem]:
    """A user's run recorded with ``run --record-stacks``: its steps, in order, as a sequence;
    and the step that failed, when the run failed on one (``failed_step.json``), after them."""
    from pathlib import Path

    from ..bench.corpus import _levels
    from ..exceptions import RunFolderError
    from ..run_folder import RunFolder
    from ..run_folder.format import FAILED_STEP
    from ..stackfile import load_stack

    run = RunFolder.open(run_dir, verify=False)
    failed = Path(run_dir) / FAILED_STEP
    try:
        _, stacks = run.stacks()
    except RunFolderError:
        if not failed.is_file():
            raise  # a folder with neither: one line, exit 2
        stacks = []
    label = Path(run_dir).name
    out = [certify(f"step{k:04d}", _levels(entries), label, ("recorded", "sequence"), sequence=label, step=k)
           for k, entries in enumerate(stacks)]
    if failed.is_file():
        out.append(certify(f"failed_step{run.steps:04d}", load_stack(failed).levels, label, ("recorded", "failed"),
                           step=run.steps))
    return out


def build(name: str, folder, command: str = ""):
    """Build the shipped set ``name`` into ``folder`` (index.json and its problems)."""
    from .problem import save_set

    return save_set(folder, name, BUILDERS[name](), VERSION, command or f"hqpbench benchmark --rebuild {name}")


def compare(name: str, folder) -> list[str]:
    """Rebuild ``name`` into ``folder`` and list how it differs from the shipped set: problems
    added or missing, problem arrays (digests) and certificates that differ, references more
    than 1e-9 apart (relative)."""
    from .problem import load_set, read_index

    build(name, folder)
    shipped, rebuilt = read_index(name), read_index(folder)
    a = {e["name"]: e for e in shipped["problems"]}
    b = {e["name"]: e for e in rebuilt["problems"]}
    out = [f"{k}: only in the shipped set" for k in a.keys() - b.keys()]
    out += [f"{k}: only in the rebuilt set" for k in b.keys() - a.keys()]
    out += [f"{k}: its arrays differ" for k in a.keys() & b.keys() if a[k]["digest"] != b[k]["digest"]]
    out += [f"{k}: certificate {a[k]['certificate']} shipped, {b[k]['certificate']} rebuilt"
            for k in a.keys() & b.keys() if a[k]["certificate"] != b[k]["certificate"]]
    refs = {p.name: p for p in load_set(name)}
    for p in load_set(folder):
        q = refs.get(p.name)
        if q is not None and p.values is not None and q.values is not None and _relative(p.values, q.values) > AGREE:
            out.append(f"{p.name}: reference values {_relative(p.values, q.values):.2g} apart")
    return sorted(out)
