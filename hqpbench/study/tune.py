"""``hqpbench tune``: Optuna searches the parameters; every trial is an ordinary run folder.

The study is data: ``study.db`` (SQLite) in the tuning folder, named after the tuning file,
readable with Optuna's own tools (``optuna.load_study(study_name=NAME,
storage="sqlite:///FOLDER/study.db")``, ``optuna-dashboard``). Trials are asked in batches of
``batch``, run on the engine, and told in trial order, so a seeded study proposes the same
trials whatever engine and however many workers run them. Constraints follow Optuna's
convention (a value <= 0 is feasible) and reach the sampler through ``constraints_func``.

Results: ``best.yaml`` (one objective; the best feasible trial as a ready-to-run experiment
file) or ``pareto/trial-NNNN.yaml`` (several objectives: the feasible Pareto set), the trial
table ``trials.csv``, and figures: optimisation history, parameter importances (PED-ANOVA, no
scikit-learn needed), Pareto front.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import logging
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import yaml

from ..exceptions import MissingDependencyError
from ..experiment.interrupts import interrupt_signals
from ..numtext import exact
from ..run_folder import replace_file
from .engine import Dispatcher
from .folder import Digests
from .pruning import PruneTask, history_of
from .runs import row_for, share_files, task_for
from .session import run_batch, study_session
from .spec import TuneSpec, base_values, variant_document

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TuneResult:
    path: Path
    status: str
    trials: int  # finished trials in the study
    best: list[dict]  # {number, params, values, run, file} of the best trial or the Pareto set
    figures: list[Path]
    feasible: int = 0  # completed trials that met every constraint
    kept: int = 0  # trials finished before this session (a resume)
    pruned: int = 0  # trials stopped early by the pruner (they count in the budget)


def _optuna():
    try:
        import optuna
    except ImportError as exc:
        raise MissingDependencyError(f"hqpbench tune needs Optuna: pip install optuna ({exc})") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _constraints(trial) -> list[float]:
    return list(trial.user_attrs.get("constraints", []))


def _sampler(optuna, spec: TuneSpec):
    constraints = _constraints if spec.constraints else None
    if spec.sampler == "random":
        return optuna.samplers.RandomSampler(seed=spec.seed)
    if spec.sampler == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=spec.seed, constraints_func=constraints,
                                             population_size=max(4, min(50, spec.trials // 4)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # constraints_func is marked experimental
        return optuna.samplers.TPESampler(seed=spec.seed, constraints_func=constraints,
                                          n_startup_trials=max(2, min(10, spec.trials // 5)))


def _suggest(trial, spec: TuneSpec) -> dict:
    out = {}
    for p in spec.parameters:
        if not p.is_range:
            out[p.key] = trial.suggest_categorical(p.key, list(p.values))
        elif p.integer:
            out[p.key] = trial.suggest_int(p.key, int(p.low), int(p.high), log=p.log)
        else:
            out[p.key] = trial.suggest_float(p.key, p.low, p.high, log=p.log)
    return out


def _start(spec: TuneSpec) -> dict | None:
    """The experiment's own values of the tuned parameters, when all lie in their ranges."""
    found = base_values(spec)
    start = {}
    for p in spec.parameters:
        v = found.get(p.key)
        if p.is_range:
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and p.low <= v <= p.high
        else:
            ok = v in p.values
        if not ok:
            log.info("the experiment's %s = %r is not in the tuned range: no start trial", p.key, v)
            return None
        start[p.key] = v
    return start


def run_tune(spec: TuneSpec, parent: str | Path | None = None, resume: str | Path | None = None,
             workers: int | None = None, scheduler: str | None = None, command: list[str] | None = None,
             tls=None,
             on_progress: Callable[[dict], None] | None = None, figures: bool = True, engine=None) -> TuneResult:
    optuna = _optuna()
    digests = Digests(spec)
    session = study_session(spec, spec.trials, parent, resume, workers, scheduler, tls, command, engine)
    with session as (engine, folder):
        storage = f"sqlite:///{(folder.path / 'study.db').resolve()}"
        study = optuna.create_study(storage=storage, study_name=spec.name, load_if_exists=True,
                                    directions=[o.direction for o in spec.objectives],
                                    sampler=_sampler(optuna, spec))
        states = optuna.trial.TrialState
        for stale in study.get_trials(deepcopy=False, states=(states.RUNNING,)):
            study.tell(stale.number, state=states.FAIL)  # left by a killed session: it never finished
        if not study.trials and spec.start == "experiment":
            start = _start(spec)
            if start is not None:
                study.enqueue_trial(start, user_attrs={"start": "the experiment's own values"})

        def finished() -> int:
            """The budget spent: trials that ran to an answer. A FAIL without an error is a trial
            stopped by a signal or left running by a killed session, and is not counted."""
            return sum(1 for t in study.get_trials(deepcopy=False, states=(states.COMPLETE, states.FAIL, states.PRUNED))
                       if t.state != states.FAIL or "error" in t.user_attrs)
        kept = finished()
        params, names = [p.key for p in spec.parameters], [m.name for m in spec.metrics]
        progress = {"total": spec.trials, "done": finished(), "failed": 0, "skipped": 0}
        status, interrupt = "completed", None
        with interrupt_signals() as signals:
            try:
                bundle = share_files(spec, engine) if finished() < spec.trials else None
                while finished() < spec.trials:
                    batch = [study.ask() for _ in range(min(spec.batch, spec.trials - finished()))]
                    asked = {}
                    for trial in batch:
                        values = _suggest(trial, spec)
                        asked[trial.number] = (trial, values, digests(values))
                    tasks = [task_for(spec, n, v, d, folder, engine.pack, label="t", bundle=bundle)
                             for n, (_, v, d) in asked.items()]
                    if spec.pruner.kind != "none":  # every trial of the batch sees the study as it was asked
                        history = history_of(study)
                        tasks = [dataclasses.replace(t, prune=PruneTask(
                            spec.pruner, spec.name, t.index, spec.objectives[0].direction,
                            next(m for m in spec.metrics if m.name == spec.objectives[0].metric), spec.steps,
                            history)) for t in tasks]
                    outcomes: dict[int, dict] = {}
                    try:
                        run_batch(Dispatcher(engine, tasks), signals, functools.partial(_keep, outcomes))
                    finally:
                        _tell(study, spec, folder, asked, outcomes, progress, on_progress)
                        folder.write_table(params, names)
            except KeyboardInterrupt as exc:
                status, interrupt = "interrupted", exc
            signals.hold()
            folder.write_table(params, names, force=True)
            best = _write_best(study, spec, folder)
            _write_trials(study, spec, folder)
            made = _figures(optuna, study, spec, folder) if figures else []
            folder.finish(status, {"best": best, "trials_finished": finished()})
        if interrupt is not None:
            interrupt.folder = folder.path  # the CLI names it, for --resume
            raise interrupt
        met = sum(1 for t in study.get_trials(deepcopy=False, states=(states.COMPLETE,)) if feasible(t))
        pruned = len(study.get_trials(deepcopy=False, states=(states.PRUNED,)))
        return TuneResult(folder.path, status, finished(), best, made, feasible=met, kept=kept, pruned=pruned)


def _keep(outcomes: dict, outcome: dict) -> None:
    outcomes[outcome["index"]] = outcome


def _tell(study, spec: TuneSpec, folder, asked: dict, outcomes: dict, progress, on_progress) -> None:
    """Tell every asked trial, in trial order: its objectives, or FAIL (failed, interrupted)."""
    import optuna

    for number in sorted(asked):
        trial, values, digest = asked[number]
        outcome = outcomes.get(number)
        if outcome is None or outcome["status"] == "interrupted":  # stopped by a signal: not part of the budget
            trial.set_user_attr("interrupted", True)
            if outcome is not None:
                row = row_for(spec, outcome, values, digest, folder)
                row["trial"] = number
                folder.record(row)
                trial.set_user_attr("run", row["run"])
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            continue
        row = row_for(spec, outcome, values, digest, folder)
        row["trial"] = number
        folder.record(row)
        found = row["metrics"]
        objectives = [found.get(o.metric, math.nan) for o in spec.objectives]
        trial.set_user_attr("run", row["run"])
        trial.set_user_attr("status", row["status"])
        trial.set_user_attr("metrics", {k: (v if v is None or math.isfinite(v) else None) for k, v in found.items()})
        for step, value in outcome.get("intermediate") or ():  # what the worker's pruner saw
            trial.report(value, step)
        if outcome.get("pruner_attrs"):
            trial.set_user_attr("pruner_attrs", outcome["pruner_attrs"])
        if row["status"] == "pruned":
            trial.set_user_attr("pruned", (row["error"] or "").splitlines()[0])
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
        elif row["status"] == "completed" and all(v is not None and math.isfinite(v) for v in objectives):
            trial.set_user_attr("constraints", [c.violation(found.get(c.metric, math.nan)) for c in spec.constraints])
            study.tell(trial, objectives)
        else:
            trial.set_user_attr("error", (row["error"] or row["status"]).splitlines()[0])
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
        progress["done"] += 1
        progress["failed"] += row["status"] not in ("completed", "pruned")
        progress["pruned"] = progress.get("pruned", 0) + (row["status"] == "pruned")
        if on_progress is not None:
            on_progress(dict(progress, last=row))


def feasible(trial) -> bool:
    return all(c <= 0 for c in trial.user_attrs.get("constraints", []))


def best_trials(study, spec: TuneSpec) -> list:
    """The best feasible trial (one objective) or the feasible Pareto set (several)."""
    import optuna

    done = [t for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)) if feasible(t)]
    if not done:
        return []
    signs = [1.0 if o.direction == "minimize" else -1.0 for o in spec.objectives]
    key = lambda t: [s * v for s, v in zip(signs, t.values)]  # noqa: E731 - minimise every entry
    if len(signs) == 1:
        return [min(done, key=lambda t: (key(t)[0], t.number))]

    def dominates(a, b):
        ka, kb = key(a), key(b)
        return all(x <= y for x, y in zip(ka, kb)) and any(x < y for x, y in zip(ka, kb))

    return [t for t in done if not any(dominates(o, t) for o in done)]


def _write_best(study, spec: TuneSpec, folder) -> list[dict]:
    chosen = best_trials(study, spec)
    out = []
    pareto = len(spec.objectives) > 1
    if pareto:
        (folder.path / "pareto").mkdir(exist_ok=True)
    for t in chosen:
        doc = variant_document(spec, dict(t.params))
        name = f"pareto/trial-{t.number:04d}.yaml" if pareto else "best.yaml"
        objectives = ", ".join(f"{o.metric} = {v:.6g} ({o.direction})" for o, v in zip(spec.objectives, t.values))
        header = (f"# {spec.name}: trial {t.number} of the tuning {folder.path.name} ({objectives})\n"
                  f"# tuned: " + ", ".join(f"{k} = {v!r}" for k, v in t.params.items()) + "\n"
                  f"# run folder: {t.user_attrs.get('run')}\n")
        replace_file(folder.path / name, (header + yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)).encode())
        out.append({"number": t.number, "params": dict(t.params), "values": list(t.values),
                    "run": t.user_attrs.get("run"), "file": name})
    return out


def _write_trials(study, spec: TuneSpec, folder) -> None:
    names = [m.name for m in spec.metrics]
    keys = [p.key for p in spec.parameters]
    header = ["number", "state", "feasible", *keys, *[f"objective:{o.metric}" for o in spec.objectives],
              *[f"constraint:{c.metric}" for c in spec.constraints], *names, "run", "error"]
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(header)
    for t in study.get_trials(deepcopy=False):
        found = t.user_attrs.get("metrics", {})
        cons = t.user_attrs.get("constraints", [])
        values = list(t.values) if t.values else [None] * len(spec.objectives)
        out.writerow([t.number, t.state.name, int(feasible(t)) if t.values else "",
                      *[t.params.get(k, "") for k in keys], *[_num(v) for v in values],
                      *[_num(cons[i]) if i < len(cons) else "" for i in range(len(spec.constraints))],
                      *[_num(found.get(n)) for n in names], t.user_attrs.get("run") or "",
                      t.user_attrs.get("error", t.user_attrs.get("pruned", ""))])
    replace_file(folder.path / "trials.csv", buf.getvalue().encode())


def _num(v):
    return "nan" if v is None else exact(v)


FEW_TRIALS = 20  # parameter importances from fewer completed trials carry a warning


def _house_style(fig) -> None:
    """hqpbench's look on an Optuna figure: white background, light grid, no grey panel."""
    fig.patch.set_facecolor("white")
    for ax in fig.axes:
        ax.set_facecolor("white")
        ax.grid(True, color="0.88", lw=0.5)
        for spine in ax.spines.values():
            spine.set_visible(True)
            spine.set_color("0.3")


def _figures(optuna, study, spec: TuneSpec, folder) -> list[Path]:
    """Optuna's own matplotlib figures; a figure Optuna cannot draw yet (too few trials) is skipped."""
    from ..plots.style import pyplot

    plt = pyplot()
    vis = optuna.visualization.matplotlib
    out = folder.path / "figures"
    out.mkdir(exist_ok=True)
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    jobs = []
    if len(spec.objectives) == 1:
        jobs.append(("history", lambda: vis.plot_optimization_history(study, target_name=spec.objectives[0].metric)))
    else:
        names = [o.metric for o in spec.objectives]
        jobs.append(("pareto", lambda: vis.plot_pareto_front(study, target_names=names,
                                                            constraints_func=_constraints if spec.constraints
                                                            else None)))
    if len(complete) >= 2 and len(spec.parameters) >= 1:
        evaluator = optuna.importance.PedAnovaImportanceEvaluator()
        for i, o in enumerate(spec.objectives):
            jobs.append((f"importance-{o.metric}", lambda i=i, o=o: vis.plot_param_importances(
                study, evaluator=evaluator, target=lambda t: t.values[i], target_name=o.metric)))
    made = []
    for name, job in jobs:
        try:
            # Optuna's figures switch matplotlib to its grey "ggplot" style: kept inside this block
            with warnings.catch_warnings(), plt.rc_context():
                warnings.simplefilter("ignore")
                ax = job()
        except (ValueError, RuntimeError, ZeroDivisionError, IndexError) as exc:
            log.info("figure %s skipped: %s", name, exc)
            plt.close("all")
            continue
        fig = ax.figure if hasattr(ax, "figure") else ax.flat[0].figure
        _house_style(fig)
        if name.startswith("importance") and len(complete) < FEW_TRIALS:
            log.warning("parameter importances from %d completed trials are indicative only (fewer than %d)",
                        len(complete), FEW_TRIALS)
            fig.axes[0].set_title(f"{fig.axes[0].get_title()}\nfrom {len(complete)} trials: indicative only",
                                  color="C3", fontsize=8)
        fig.set_size_inches(6.0, 3.6)
        path = out / f"{name}.png"
        fig.savefig(path, bbox_inches="tight", dpi=150)
        plt.close(fig)
        made.append(path)
    chosen = best_trials(study, spec)
    first = study.trials[0] if study.trials else None
    if chosen and first is not None and first.user_attrs.get("run") and chosen[0].number != first.number:
        from .results_figures import series_against

        runs = {f"trial {first.number}" + (" (the experiment's values)" if first.user_attrs.get("start") else ""):
                first.user_attrs["run"], f"trial {chosen[0].number} (best)": chosen[0].user_attrs["run"]}
        drawn = series_against(folder, spec, runs, out / "first-and-best.png")
        if drawn is not None:
            made.append(drawn)
    return made
