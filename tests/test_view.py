"""hqpbench view and video without a browser: the page's data decodes to the run folder's poses
within the stated quantisation, the page is self-contained and small, the video has the run's
duration at its frame rate."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from view_runs import decode, decoded_poses, make_runs, page_data

from hqpbench.run_folder import RunFolder
from hqpbench.view import write_view
from hqpbench.view.video import frame_times, main_residuals, state_at, write_video


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return make_runs(tmp_path_factory.mktemp("runs"))


@pytest.fixture(scope="module")
def page(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("page") / "view.html"
    write_view([runs["prioritized"]], out)
    return out


def test_decoded_poses_equal_the_recorded_ones_within_the_quantisation(page, runs):
    run = RunFolder.open(runs["prioritized"])
    data = page_data(page)["runs"][0]
    for name in ("shapes", "frames"):
        _, recorded = run.poses(name)
        decoded = decoded_poses(data, name)
        assert decoded.shape == recorded.shape
        step = data["grid"]["scale"]
        assert np.abs(decoded[..., :3] - recorded[..., :3]).max() <= 0.5 * step + 1e-7
        assert step < 5e-5  # [m] a 2 m scene on 65535 steps
        assert np.abs(decoded[..., 3:] - recorded[..., 3:]).max() <= 0.5 / 32767 + 1e-7


def test_decoded_pair_distances_and_points_equal_the_recorded_ones(page, runs):
    run = RunFolder.open(runs["prioritized"])
    names, recorded = run.pairs()
    pairs = page_data(page)["runs"][0]["pairs"]
    assert pairs["names"] == names
    codes = decode(pairs["data"]).astype(float)
    d = codes[..., 0] * pairs["distance_scale"]
    assert np.abs(d - recorded[..., 0]).max() <= 0.5 * pairs["distance_scale"] + 1e-7
    assert pairs["distance_scale"] < 1e-4  # [m] a distance is shown to 0.1 mm or better


def test_plots_carry_the_run_series(page, runs):
    run = RunFolder.open(runs["prioritized"])
    plots = {p["title"]: p for p in page_data(page)["runs"][0]["plots"]}
    residuals = plots["task residuals"]["series"]
    np.testing.assert_allclose(decode(residuals["t"]), run.tasks.data[:, 0], rtol=1e-6)
    for column in residuals["columns"]:
        np.testing.assert_allclose(decode(column["values"]), run.tasks[column["label"]], rtol=1e-6, atol=1e-30)
    saturated = {c["label"]: decode(c["values"]) for c in plots["saturated inequality rows"]["series"]["columns"]}
    np.testing.assert_array_equal(saturated["total"], run.levels["saturated:total"])


def test_a_2000_step_run_page_is_small_and_fetches_nothing(page, runs):
    assert len(RunFolder.open(runs["prioritized"]).qdot.data) == 2000
    size = page.stat().st_size
    assert size < 3e6, size  # the libraries (0.75 MB) included
    text = page.read_text()
    # no external resource: nothing loaded by src or href, no fetch, no CDN address
    assert not re.search(r'<(script|link|img)[^>]+(src|href)=', text)
    assert "cdn." not in text.lower() and "unpkg" not in text.lower()


def test_long_runs_are_thinned_to_the_asked_frames(runs, tmp_path):
    out = write_view([runs["prioritized"]], tmp_path / "thin.html", max_frames=100)
    data = page_data(out)["runs"][0]
    t = decode(data["t"])
    assert data["thinned"] and len(t) == 100
    assert t[0] == 0 and t[-1] == pytest.approx(20.0)  # both ends kept


def test_cli_view_writes_the_page_and_refuses_a_folder_that_is_not_a_run(runs, tmp_path):
    out = tmp_path / "two.html"
    done = subprocess.run([sys.executable, "-m", "hqpbench.cli", "view", str(runs["prioritized"]), str(runs["single"]),
                           "-o", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert [r["status"] for r in page_data(out)["runs"]] == ["completed", "completed"]
    bad = subprocess.run([sys.executable, "-m", "hqpbench.cli", "view", str(tmp_path)], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert str(tmp_path) in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_frame_times_and_states():
    assert len(frame_times(20.0, 30)) == 601 and frame_times(20.0, 30)[-1] == pytest.approx(20.0)
    t = np.arange(11) * 0.1
    assert [state_at(t, x) for x in (0.0, 0.049, 0.1, 0.35, 5.0)] == [0, 0, 1, 3, 10]


def test_main_residuals_are_the_moving_equality_tasks(runs):
    assert main_residuals(RunFolder.open(runs["prioritized"])) == ["reaching", "gaze"]


def test_video_has_the_runs_duration_at_its_rate_and_shows_the_motion(runs, tmp_path):
    import imageio.v2 as imageio

    out = write_video([runs["single"]], tmp_path / "single.mp4", fps=10)
    reader = imageio.get_reader(out)
    frames = [f for f in reader]
    meta = reader.get_meta_data()
    duration = RunFolder.open(runs["single"]).q.data[-1, 0]
    assert len(frames) == int(np.floor(duration * 10 + 1e-9)) + 1 == 41
    assert meta["fps"] == pytest.approx(10) and meta["duration"] == pytest.approx(len(frames) / 10, abs=0.1)
    picture = [f[:560].astype(float) for f in frames]  # above the text bar
    for f in (picture[0], picture[-1]):
        assert (f.std(axis=2) > 10).mean() > 0.01  # coloured pixels: not a blank frame
        assert (np.abs(f - 255).max(axis=2) > 30).mean() > 0.02  # something drawn on white
    changed = np.abs(picture[-1] - picture[0]).max(axis=2) > 40
    assert changed.mean() > 0.002  # the arm reached forward


def test_gif_is_a_loop_at_ten_frames_a_second(runs, tmp_path):
    from PIL import Image

    out = write_video([runs["single"], runs["single"]], tmp_path / "two.gif", gif=True)
    with Image.open(out) as gif:
        assert gif.info.get("loop") == 0 and gif.info.get("duration") == 100
        count = gif.n_frames
        width = gif.size[0]
    assert count == 41 and width == 480  # two runs side by side at half size


def test_cli_video_ends_with_the_frames_it_wrote(runs, tmp_path):
    import re

    from PIL import Image

    out = tmp_path / "one.gif"
    done = subprocess.run([sys.executable, "-m", "hqpbench.cli", "video", str(runs["single"]), "--gif", "-o", str(out),
                           "--quiet"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    said = re.search(r"(\d+) frames in ([\d.]+) s, (\d+) ms a frame", done.stdout)
    with Image.open(out) as gif:
        assert said and int(said.group(1)) == gif.n_frames, done.stdout


def test_cli_video_refuses_a_bad_rate(runs):
    done = subprocess.run([sys.executable, "-m", "hqpbench.cli", "video", str(runs["single"]), "--fps", "0"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "--fps" in done.stderr and "Traceback" not in done.stderr



def test_a_panda_page_embeds_its_collision_meshes_triangle_for_triangle(tmp_path):
    from hqpbench.experiment import load_experiment, run_experiment

    config = load_experiment(Path(__file__).resolve().parents[1] / "experiments" / "corpus" / "panda_sphere.yaml",
                             [("steps", 3)])
    run = RunFolder.open(run_experiment(config, out_dir=tmp_path, backend="direct").path)
    data = page_data(write_view([run.path], tmp_path / "panda.html"))["runs"][0]
    meshes = [(s, e) for s, e in zip(run.scene.shapes, data["scene"]["shapes"]) if s["type"] == "mesh"]
    assert len(meshes) >= 8
    for recorded, embedded in meshes:
        faces = [line.split()[1:] for line in Path(recorded["mesh"]).read_text().splitlines()
                 if line.startswith("f ")]
        vertices = sum(line.startswith("v ") for line in Path(recorded["mesh"]).read_text().splitlines())
        index = decode(embedded["mesh"]["index"])
        assert index.shape == (sum(len(f) - 2 for f in faces), 3)  # fans of each polygon
        assert decode(embedded["mesh"]["positions"]).shape == (vertices, 3)
        assert 0 <= index.min() and index.max() < vertices


def test_a_run_recorded_before_the_pairs_stream_is_still_drawn(runs, tmp_path):
    """A folder of the format without per-pair distances (made before they were recorded): the
    page draws it, with no pair segments and no closest-pair plot, instead of refusing it."""
    import json
    import shutil

    old = tmp_path / runs["single"].name
    shutil.copytree(runs["single"], old)
    manifest = json.loads((old / "manifest.json").read_text())
    # no pairs stream, no pairs in scene.json (so no checksum of the rewritten scene.json either)
    del manifest["series"]["pairs"], manifest["files"]["series/pairs.bin"], manifest["files"]["scene.json"]
    (old / "manifest.json").write_text(json.dumps(manifest))
    (old / "series" / "pairs.bin").unlink()
    scene = json.loads((old / "scene.json").read_text())
    del scene["pairs"]
    (old / "scene.json").write_text(json.dumps(scene))
    data = page_data(write_view([old], tmp_path / "old.html"))["runs"][0]
    assert data["pairs"] is None and data["scene"]["pairs"] == []
    titles = [p["title"] for p in data["plots"]]
    assert "closest collision pair" not in titles and "task residuals" in titles
    assert decoded_poses(data, "shapes").shape[0] == len(RunFolder.open(old).q.data)
