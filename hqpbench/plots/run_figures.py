"""Figures of stored runs: the paper's Fig. 6, 7 and 9, and a plain view of any run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import RunFolderError
from ..run_folder import RunFolder
from ..run_folder.derived import tracking as tracking_error
from .style import COLUMN_WIDTH, pyplot, save

VALUE_FLOOR = 1e-12  # level values below this are round-off of a level met exactly


def _positive(values: np.ndarray) -> np.ndarray:
    # log axes cannot show exact zeros (a satisfied inequality): draw them as gaps
    out = np.asarray(values, dtype=float).copy()
    out[out <= 0] = np.nan
    return out


def _task(run: RunFolder, name: str) -> np.ndarray:
    if name not in run.tasks.header:
        raise RunFolderError(f"{run.path}: the run has no task {name!r} (tasks: {', '.join(run.tasks.header[1:])}); "
                             f"is it the right experiment?")
    return run.tasks[name]


def fig6(single: RunFolder, prioritized: RunFolder, out_dir: Path, formats) -> list[Path]:
    """Reaching and gaze errors over time, single level (top) against prioritized (bottom)."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(COLUMN_WIDTH, 3.4), sharex=True)
    columns = {}
    for ax, run, label in ((axes[0], single, "single"), (axes[1], prioritized, "prioritized")):
        t = run.tasks["t"]
        reach, gaze = _task(run, "reaching"), _task(run, "gaze")
        ax.semilogy(t, _positive(reach), label=r"reaching $\|p_h - p_t\|$ [m]")
        ax.semilogy(t, _positive(gaze), label=r"gaze $\|\vec{ov} \times \vec{op_t}\|$ [m$^2$]")
        ax.set_title("reaching and gaze in one level" if label == "single" else "reaching (1) > gaze (2)")
        ax.set_ylabel("task error")
        columns.update({f"{label}:t": t, f"{label}:reaching": reach, f"{label}:gaze": gaze})
    axes[0].legend(loc="lower left")
    axes[1].set_xlabel("time [s]")
    fig.tight_layout()
    return save(fig, out_dir, "fig6_prioritization", formats, columns)


def foil(hqp: RunFolder, field: RunFolder, out_dir: Path, formats) -> list[Path]:
    """The paper's Section I foil: collision avoidance as inequalities (the hierarchy) against a
    repulsive potential field written as an equality task; the reach, and how close the arm
    comes to the bars."""
    plt = pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(COLUMN_WIDTH, 3.4), sharex=True)
    columns = {}
    for run, label, style in ((hqp, "inequalities (HQP)", "-"), (field, "potential field (equality)", "--")):
        t = run.tasks["t"]
        reach = _task(run, "reaching")
        top.semilogy(t, _positive(reach), style, label=label)
        names, pairs = run.pairs()
        arm = [i for i, n in enumerate(names) if "ARM" in n and "bar" in n]
        closest = pairs[:, arm, 0].min(axis=1) if arm else np.full(len(t), np.nan)
        bottom.plot(t, closest, style, label=label)
        key = "hqp" if run is hqp else "field"
        columns.update({f"{key}:t": t, f"{key}:reaching": reach, f"{key}:arm_bar_distance": closest})
    d_min = next((c.get("d_min") for c in hqp.config.get("constraints", []) if c.get("type") == "collision"), None)
    d_act = next((c.get("d_act") for c in field.config.get("constraints", []) if c.get("type") == "repulsion"), None)
    for value, text in ((d_min, "d_min"), (d_act, "d_act")):
        if value is not None:
            bottom.axhline(value, color="0.5", lw=0.6, ls=":")
            bottom.annotate(text, xy=(0, value), xytext=(2, 2), textcoords="offset points", fontsize=6)
    top.set_ylabel(r"reaching $\|p_h - p_t\|$ [m]")
    top.legend(loc="lower left", fontsize=6)
    top.set_title("Scenario 1: collision avoidance as inequalities or as a potential field")
    bottom.set_ylabel("arm to bars [m]")
    bottom.set_xlabel("time [s]")
    bottom.set_ylim(0, 0.15)
    fig.tight_layout()
    return save(fig, out_dir, "foil_potential_field", formats, columns)


#: the unit of each task type's residual ||f|| (or ||max(0, g)||), for legends
RESIDUAL_UNITS = {"PositionTask": "m", "OrientationTask": "rad", "PoseTask": "m, rad", "PostureTask": "rad",
                  "JointLimitTask": "rad", "CollisionTask": "m", "ComPolygonTask": "m", "ComPointTask": "m",
                  "GazeTask": "m$^2$", "AttractorTask": "m$^2$", "VisionFieldTask": "m", "RepulsionTask": "m"}


def _clip_first_step(ax, x, series) -> None:
    """The first step compiles the solver (tens of ms): clip the axis to the steady cost and say so."""
    if len(x) < 3 or not series:
        return
    steady = max(float(np.percentile(s[1:], 99.5)) for s in series)
    first = max(float(s[0]) for s in series)
    if first > 2 * steady > 0:
        ax.set_ylim(0, 1.6 * steady)
        ax.annotate(f"step 0: {first:.0f} ms (compiling), clipped", xy=(x[0], 1.55 * steady), fontsize=6,
                    va="top", ha="left", xytext=(4, 0), textcoords="offset points")


def fig7(run: RunFolder, out_dir: Path, formats) -> list[Path]:
    """Cost of preparing and solving the stack per step; saturated inequalities per step."""
    plt = pyplot()
    step = run.timing["step"]
    # preparing: FK, task rows, and the residual pass that makes the step's closest-point query
    prepare = sum(run.timing[p] for p in ("kinematics", "build", "residuals") if p in run.timing.header) * 1e3
    solve = run.timing["solve"] * 1e3
    level = next((h for h in run.levels.header if h.startswith("saturated:") and h != "saturated:total"), None)
    if level is None:
        raise RunFolderError(f"{run.path}: levels.csv has no saturated:<level> column")
    saturated = run.levels[level]
    rows = run.record.task_rows("inequality_rows")
    n_collision, n_limits = rows.get("collision", 0), rows.get("joint_limits", 0)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(COLUMN_WIDTH, 3.4), sharex=True)
    top.plot(step, prepare, label="prepare (kinematics, distances, rows)")
    top.plot(step, solve, label="solve")
    top.set_ylabel("time per step [ms]")
    _clip_first_step(top, step, [prepare, solve])
    top.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, frameon=False, fontsize=6)
    bottom.plot(step, saturated, color="C2")
    bottom.set_ylabel(r"saturated $N_c$")
    bottom.set_xlabel("iteration")
    bottom.set_title(f"saturated rows of the {level.split(':', 1)[1]} level "
                     f"({n_collision} collision, {n_limits} joint-limit rows)")
    fig.tight_layout()
    columns = {"step": step, "prepare_ms": prepare, "solve_ms": solve, "saturated": saturated,
               "collision_rows": np.array([n_collision]), "joint_limit_rows": np.array([n_limits])}
    return save(fig, out_dir, "fig7_cost_and_saturation", formats, columns)


def fig9(run: RunFolder, out_dir: Path, formats) -> list[Path]:
    """Scenario 2: task residuals over the iterations."""
    plt = pyplot()
    names = ("attractor", "gaze", "vision field")
    units = {"attractor": r"$P_a$ [m$^2$]", "gaze": r"gaze [m$^2$]", "vision field": r"$\max(0, r - d)$ [m]"}
    iteration = np.arange(len(run.tasks["t"]))
    fig, axes = plt.subplots(3, 1, figsize=(COLUMN_WIDTH, 3.8), sharex=True)
    columns = {"iteration": iteration, "t": run.tasks["t"]}
    for ax, name in zip(axes, names):
        values = _task(run, name)
        if name == "attractor":  # P_a falls over three decades: on a linear axis its tail is invisible
            ax.semilogy(iteration, _positive(values))
        else:
            ax.plot(iteration, values)
        ax.set_ylabel(units[name])
        ax.set_title(f"level {names.index(name) + 1}: {name}")
        columns[name] = values
    axes[-1].set_xlabel("iteration")
    fig.tight_layout()
    return save(fig, out_dir, "fig9_scenario2_residuals", formats, columns)


def overview(run: RunFolder, out_dir: Path, formats) -> list[Path]:
    """Every task's residual, every level's optimal value, and the timings of one run."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(COLUMN_WIDTH, 4.6), sharex=True)
    t = run.tasks["t"]
    columns = {"t": t}
    types = run.record.task_rows("type")
    for name in run.tasks.header[1:]:
        unit = RESIDUAL_UNITS.get(types.get(name))
        axes[0].semilogy(t, _positive(run.tasks[name]), label=f"{name} [{unit}]" if unit else name)
        columns[f"residual:{name}"] = run.tasks[name]
    axes[0].set_ylabel("residual (each task's unit)")  # m, m^2 or rad: given in the legend
    axes[0].legend(fontsize=5, ncol=2, loc="best")
    t_lv = run.levels["t"]
    columns["t_step"] = t_lv
    for name in (h for h in run.levels.header if h.startswith("value:")):
        # a level met exactly has an optimal value of round-off (1e-39 ...): drawn at the floor
        axes[1].semilogy(t_lv, np.maximum(_positive(run.levels[name]), VALUE_FLOOR), label=name.split(":", 1)[1])
        columns[name] = run.levels[name]
    axes[1].set_ylabel(f"level optimal value\n(below {VALUE_FLOOR:g}: at {VALUE_FLOOR:g})")
    axes[1].legend(fontsize=5, loc="best")
    parts = []
    for part in (p for p in ("kinematics", "build", "residuals", "solve", "record") if p in run.timing.header):
        axes[2].plot(t_lv[: len(run.timing[part])], run.timing[part] * 1e3, label=part)
        columns[f"{part}_ms"] = run.timing[part] * 1e3
        parts.append(run.timing[part] * 1e3)
    _clip_first_step(axes[2], t_lv, parts)
    axes[2].set_ylabel("time per step [ms]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(fontsize=5, loc="upper right")
    axes[0].set_title(f"{run.name} ({run.record.status})")
    fig.tight_layout()
    return save(fig, out_dir, f"overview_{run.name}", formats, columns)


def tracking(run: RunFolder, out_dir: Path, formats, worst: int = 4) -> list[Path]:
    """A closed-loop run: |measured - commanded| over time, the largest over the joints and the
    ``worst`` joints' own, log scale (the floor is the protocol's resolution)."""
    record = tracking_error(run)
    t, names, error, largest = record.t, record.names, record.error, record.largest()
    order = np.argsort(np.nan_to_num(record.peak(), nan=0.0))[::-1][:worst]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH, 2.2))
    ax.semilogy(t, _positive(largest), color="k", lw=1.0, label="largest over the joints")
    for j in order:
        ax.semilogy(t, _positive(error[:, j]), lw=0.7, label=names[j])
    hil = run.manifest.get("hil") or {}
    model = ", ".join(f"{k} {v:g}" for k, v in (hil.get("drive_model") or {}).items()) or "ideal drives"
    ax.set_title(f"{run.name}: tracking, {hil.get('profile', '?')} ({model})", fontsize=7)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("|measured - commanded| [rad]")
    ax.legend(fontsize=5, loc="best")
    fig.tight_layout()
    columns = {"t": t, "largest": largest, **{f"error:{names[j]}": error[:, j] for j in order}}
    return save(fig, out_dir, f"tracking_{run.name}", formats, columns)


def hil_comparison(ideal: RunFolder, lag: RunFolder, out_dir: Path, formats) -> list[Path]:
    """Scenario 1 closed through ideal and through lagging drives: the collision margin, the
    feet, the CoM and the reaching residual, one panel each, ideal solid and lagging dashed."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(2 * COLUMN_WIDTH, 3.6), sharex=True)
    columns = {}
    model = ", ".join(f"{k} {v:g}" for k, v in ((lag.manifest.get("hil") or {}).get("drive_model") or {}).items())
    for run, style, label in ((ideal, "-", "ideal drives"), (lag, "--", f"lagging drives ({model})")):
        t = run.tasks["t"]
        columns[f"{label}:t"] = t
        margin = run.margins["collision"]
        axes[0, 0].plot(t, margin * 1e3, style, color="C0", label=label)
        for name, color in (("right foot", "C1"), ("left foot", "C2")):
            axes[0, 1].semilogy(t, _positive(run.tasks[name]), style, color=color, label=f"{name}, {label}")
            columns[f"{label}:{name}"] = run.tasks[name]
        axes[1, 0].semilogy(t, _positive(run.tasks["com"]), style, color="C3", label=label)
        axes[1, 1].plot(t, run.tasks["reaching"], style, color="C4", label=label)
        columns.update({f"{label}:collision margin": margin, f"{label}:com": run.tasks["com"],
                        f"{label}:reaching": run.tasks["reaching"]})
    axes[0, 0].axhline(0.0, color="0.4", lw=0.6)
    axes[0, 0].set_ylabel("collision margin [mm]\n(d - d_min, closest pair)")
    axes[0, 1].set_ylabel("feet residual [m, rad]")
    axes[1, 0].set_ylabel("CoM residual [m]")
    axes[1, 1].set_ylabel("reaching residual [m]")
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    for ax in axes.flat:
        ax.legend(fontsize=5, loc="best")
    fig.suptitle("Scenario 1, hardware in the loop: every step from the joints' answers", fontsize=8)
    fig.tight_layout()
    return save(fig, out_dir, "hil_scenario1", formats, columns)
