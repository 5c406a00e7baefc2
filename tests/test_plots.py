"""hqpbench plot: every figure from stored runs, its CSV equal to the run's series, identical
when regenerated, and clear messages for missing or incomplete folders."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hqpbench.exceptions import RunFolderError
from hqpbench.experiment import load_experiment, run_experiment
from hqpbench.illustration_sets import FIG1, compute, optimal_set
from hqpbench.paper import reusable_run
from hqpbench.plots import plot_illustrations, plot_runs
from hqpbench.run_folder import RunFolder

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("scenario1_prioritized", "scenario1_single_level", "scenario2")
FIGURES = ("fig5_scenario1_snapshots", "fig6_prioritization", "fig7_cost_and_saturation", "fig8_scenario2_snapshots",
           "fig9_scenario2_residuals", *(f"overview_{n}" for n in NAMES))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    return {name: run_experiment(load_experiment(ROOT / "experiments" / f"{name}.yaml", [("steps", 40)]),
                                 out_dir=out).path for name in NAMES}


@pytest.fixture(scope="module")
def plotted(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("plots")
    written = plot_runs(list(runs.values()), out)
    return out, written


def _cell(text):
    if text == "":
        return np.nan  # padding of a shorter column
    try:
        return float(text)
    except ValueError:
        return text


def _columns(path):
    """A figure CSV, read with the csv module only: columns may differ in length."""
    import csv

    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    out = {}
    for j, name in enumerate(rows[0]):
        values = [_cell(row[j]) for row in rows[1:]]
        while values and isinstance(values[-1], float) and np.isnan(values[-1]):
            values.pop()
        out[name] = np.array(values) if all(isinstance(v, float) for v in values) else values
    return out


def test_every_figure_is_written_as_pdf_png_and_csv(plotted):
    out, written = plotted
    for name in FIGURES:
        pdf, png, csv = (out / f"{name}.{ext}" for ext in ("pdf", "png", "csv"))
        assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 5000, name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000, name
        assert csv.stat().st_size > 0 and csv in written


def test_csv_beside_each_figure_equals_the_stored_series(plotted, runs):
    out, _ = plotted
    tasks = {name: _columns(runs[name] / "tasks.csv") for name in NAMES}
    fig6 = _columns(out / "fig6_prioritization.csv")
    for label, name in (("single", "scenario1_single_level"), ("prioritized", "scenario1_prioritized")):
        np.testing.assert_array_equal(fig6[f"{label}:reaching"], tasks[name]["reaching"])
        np.testing.assert_array_equal(fig6[f"{label}:gaze"], tasks[name]["gaze"])
    fig7 = _columns(out / "fig7_cost_and_saturation.csv")
    levels = _columns(runs["scenario1_prioritized"] / "levels.csv")
    timing = _columns(runs["scenario1_prioritized"] / "timing.csv")
    np.testing.assert_array_equal(fig7["saturated"], levels["saturated:constraints"])
    np.testing.assert_allclose(fig7["solve_ms"], timing["solve"] * 1e3, rtol=1e-15)
    assert fig7["collision_rows"][0] == 33 and fig7["joint_limit_rows"][0] == 56
    fig9 = _columns(out / "fig9_scenario2_residuals.csv")
    for name in ("attractor", "gaze", "vision field"):
        np.testing.assert_array_equal(fig9[name], tasks["scenario2"][name])
    overview = _columns(out / "overview_scenario2.csv")
    for name, values in tasks["scenario2"].items():
        if name != "t":
            np.testing.assert_array_equal(overview[f"residual:{name}"], values)
    snapshots = _columns(out / "fig5_scenario1_snapshots.csv")  # start, single-level trade-off, prioritized end
    q = _columns(runs["scenario1_prioritized"] / "q.csv")
    q_single = _columns(runs["scenario1_single_level"] / "q.csv")
    last, last_single = len(q["t"]) - 1, len(q_single["t"]) - 1
    assert snapshots["run"] == ["scenario1_prioritized", "scenario1_single_level", "scenario1_prioritized"]
    np.testing.assert_array_equal(snapshots["step"], [0, last_single, last])
    np.testing.assert_array_equal(snapshots["RARM_JOINT0"], [q["RARM_JOINT0"][0], q_single["RARM_JOINT0"][-1],
                                                             q["RARM_JOINT0"][-1]])
    fig8 = _columns(out / "fig8_scenario2_snapshots.csv")  # the middle frame: the last state outside the field
    vision = tasks["scenario2"]["vision field"]
    inside = np.flatnonzero(vision > 0)
    middle = inside[0] - 1 if inside.size else (len(vision) - 1) // 2
    assert fig8["step"][1] == middle and (not inside.size or vision[int(middle)] == 0)


def test_regenerating_gives_identical_csv(plotted, runs, tmp_path):
    out, _ = plotted
    plot_runs(list(runs.values()), tmp_path, formats=("png",))
    for name in FIGURES:
        assert (tmp_path / f"{name}.csv").read_bytes() == (out / f"{name}.csv").read_bytes(), name


def test_missing_and_incomplete_run_folders_say_what_to_run(runs, tmp_path):
    with pytest.raises(RunFolderError, match=r"no such run folder; `hqpbench run EXPERIMENT.yaml` makes one"):
        RunFolder.open(tmp_path / "absent")
    broken = tmp_path / "broken"
    shutil.copytree(runs["scenario2"], broken)
    (broken / "series" / "tasks.bin").unlink()
    with pytest.raises(RunFolderError, match=r"broken: missing series/tasks.bin, listed in the manifest; the folder "
                                             r"is incomplete"):
        RunFolder.open(broken)
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "plot", str(broken), "-o", str(tmp_path / "p")],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip() == f"error: {broken}: missing series/tasks.bin, listed in the manifest; the folder " \
                                 "is incomplete"


def test_illustrations_are_the_solved_optimal_sets(tmp_path):
    plot_illustrations(compute(), tmp_path, formats=("png",))
    fig1 = _columns(tmp_path / "fig1_polytope.csv")
    assert np.all(fig1["x2"] >= np.abs(fig1["x1"]) - 1e-9)  # closed form: y >= |x|
    assert len(fig1["x1"]) == len(optimal_set(FIG1.levels))
    fig3 = _columns(tmp_path / "fig3_points_m_p.csv")
    assert np.all(fig3["set_x2"] == 0) and fig3["set_x1"].min() == pytest.approx(1) \
        and fig3["set_x1"].max() == pytest.approx(2)  # the segment x in [1, 2] of y = 0
    np.testing.assert_allclose([fig3["point_x1"][2], fig3["point_x2"][2]], [1, 0], atol=1e-6)  # P
    np.testing.assert_allclose(fig3["level2_cost"], [1.5, 1.0, 1.0], atol=1e-6)  # M worse than P
    fig4 = _columns(tmp_path / "fig4_optimal_sets.csv")
    for tag in ("a_equality_first", "a_inequalities_first"):  # common solutions: x = y >= 1 either way
        x, y = fig4[f"{tag}:x1"], fig4[f"{tag}:x2"]
        x, y = x[~np.isnan(x)], y[~np.isnan(y)]
        np.testing.assert_allclose(x, y, atol=1e-9)
        assert x.min() == pytest.approx(1.0)
    b_x, b_y = fig4["b:x1"], fig4["b:x2"]
    assert np.all(b_x[~np.isnan(b_x)] == 0) and np.nanmin(b_y) == pytest.approx(0)  # on the line, y >= 0
    c_x, c_y = fig4["c:x1"], fig4["c:x2"]
    np.testing.assert_allclose(c_x[~np.isnan(c_x)], 1.0, atol=1e-9)  # the polytope's face nearest the line
    assert np.nanmin(c_y) == pytest.approx(0)


def test_paper_reuses_only_completed_runs_of_the_same_configuration(runs):
    runs_dir = runs["scenario2"].parent
    same = load_experiment(ROOT / "experiments" / "scenario2.yaml", [("steps", 40)])
    other = load_experiment(ROOT / "experiments" / "scenario2.yaml", [("steps", 41)])
    assert reusable_run(runs_dir, same) == runs["scenario2"]
    assert reusable_run(runs_dir, other) is None


def test_paper_does_not_reuse_a_run_made_by_other_software(runs, tmp_path):
    """Same configuration and version number, but another source digest (changed code) or
    another package version: the run is not reused."""
    same = load_experiment(ROOT / "experiments" / "scenario2.yaml", [("steps", 40)])
    for key, value in (("source_digest", "0" * 64), ("packages", {"cvxpy": "0.0"})):
        copy = tmp_path / key / runs["scenario2"].name
        shutil.copytree(runs["scenario2"], copy)
        manifest = json.loads((copy / "manifest.json").read_text())
        manifest[key] = value
        (copy / "manifest.json").write_text(json.dumps(manifest))
        assert reusable_run(copy.parent, same) is None


def test_the_target_mark_sits_on_the_rendered_target(runs):
    """The ring drawn over the snapshots (so that a reached target stays visible) is where the
    renderer put the target sphere: inside the box of its green pixels, found in the image."""
    from hqpbench._c_output import c_output_silenced
    from hqpbench.plots.snapshots import RenderedScene
    from hqpbench.run_folder import RunFolder

    run = RunFolder.open(runs["scenario1_prioritized"])
    with c_output_silenced((1, 2)):
        scene = RenderedScene(run)
    try:
        scene.place(0)  # at t = 0 the hand is far from the target: the sphere is in plain view
        image = scene.image().astype(int)
        (u, v), = scene.project(scene.targets)
    finally:
        scene.close()
    green = (image[:, :, 1] > image[:, :, 0] + 30) & (image[:, :, 1] > image[:, :, 2] + 30)
    rows, cols = np.nonzero(green)
    assert len(rows) > 20
    assert cols.min() <= u <= cols.max() + 1 and rows.min() <= v <= rows.max() + 1
    assert abs(u - (cols.min() + cols.max() + 1) / 2) < 2 and abs(v - (rows.min() + rows.max() + 1) / 2) < 2


def test_outcomes_are_what_the_robot_model_says_of_the_stored_configurations(runs):
    """plots/outcomes.md in the paper's terms, from the recorded frames; checked against forward
    kinematics of the stored q by the robot layer: the hand's final distance to its target, and
    the gaze angle between the camera's optical axis and the direction of the object."""
    from hqpbench.plots.outcomes import outcomes
    from hqpbench.robot import load_robot
    from hqpbench.run_folder.derived import gaze_angles

    run = RunFolder.open(runs["scenario1_prioritized"])
    row = outcomes(run)
    robot = load_robot("hrp2_standin")
    try:
        q = run.q.data[:, 1:]
        robot.update(q[-1], check_limits=False)
        target = np.asarray(run.scene.targets[0]["position"])
        assert row["reaching: final distance [m]"] == pytest.approx(
            np.linalg.norm(robot.frame_position("r_hand") - target), abs=1e-6)  # float32 poses
        gaze = run.scene.gaze[0]
        angles = gaze_angles(run)
        for k in (0, len(q) // 2, len(q) - 1):
            robot.update(q[k], check_limits=False)
            origin, rotation = robot.frame_pose(gaze["camera"])
            axis = rotation @ np.asarray(gaze["axis"])
            to = (np.asarray(gaze["target"]) - origin) / np.linalg.norm(np.asarray(gaze["target"]) - origin)
            assert angles[k] == pytest.approx(np.degrees(np.arccos(np.clip(axis @ to, -1, 1))), abs=1e-3)
        # the summary's angle (what `run` prints), against the residual |ov x op_t| = |op_t| sin(angle)
        # with a unit optical axis, at the last state
        final = run.summary["gaze_deg"][gaze["task"]]["final"]
        distance = np.linalg.norm(np.asarray(gaze["target"]) - origin)
        residual = run.tasks[gaze["task"]][-1]
        assert final == pytest.approx(np.degrees(np.arcsin(residual / distance)), abs=1e-3)
    finally:
        robot.close()
    assert row["gaze: final [deg]"] == pytest.approx(angles[-1])
