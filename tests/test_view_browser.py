"""The viewer page in a real headless Chromium (Debian's, driven by Playwright), opened from a
file:// URL with every other request refused: it loads without console errors, draws, follows
the scrubber and the play button, shows pair distances on hover, plays two runs in sync, and a
sweep's page opens a row's run.

Skipped, with the reason, where Chromium or Playwright is missing; under CI (``CI`` set) or with
``HQPBENCH_REQUIRE_BROWSER=1`` a missing browser fails instead (.ci/run installs both)."""

import csv
import io
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from study_files import sweep_file
from view_runs import make_runs

from hqpbench.run_folder import RunFolder
from hqpbench.study import load_sweep, run_sweep
from hqpbench.view import write_view
from hqpbench.view.video import state_at

CHROMIUM_ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
BACKGROUND = np.array([0xF4, 0xF5, 0xF7])  # the scene's clear colour


def _chromium() -> str | None:
    for candidate in (os.environ.get("HQPBENCH_CHROMIUM"), "chromium", "chromium-browser", "google-chrome"):
        if candidate and shutil.which(candidate):
            return shutil.which(candidate)
    return None


def _missing(reason: str):
    if os.environ.get("CI") or os.environ.get("HQPBENCH_REQUIRE_BROWSER") == "1":
        pytest.fail(f"{reason}, and this run requires the browser tests (CI or HQPBENCH_REQUIRE_BROWSER=1)")
    pytest.skip(f"{reason}: apt-get install chromium; pip install playwright")


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("Playwright is not installed")
    executable = _chromium()
    if executable is None:
        _missing("no Chromium found (chromium, chromium-browser, google-chrome or HQPBENCH_CHROMIUM)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
        yield b
        b.close()


class Page:
    """A page opened from disk with the network refused, its console errors and refused requests."""

    def __init__(self, browser, path: Path):
        self.errors, self.refused = [], []
        self.context = browser.new_context(viewport={"width": 1280, "height": 760})
        self.context.route("**/*", self._route)
        self.page = self.context.new_page()
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(path.resolve().as_uri())

    def _route(self, route):
        if route.request.url.startswith("file://"):
            route.continue_()
        else:
            self.refused.append(route.request.url)
            route.abort()

    def ready(self):
        self.page.wait_for_selector("body[data-ready='1']", timeout=60_000)
        self.page.wait_for_timeout(300)  # one animation frame at least

    def canvas(self) -> np.ndarray:
        from PIL import Image

        png = self.page.locator("#scene").screenshot()
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)

    def scrub(self, t: float):
        self.page.locator("#scrubber").evaluate(
            "(el, t) => { el.value = t; el.dispatchEvent(new Event('input')); }", t)
        self.page.wait_for_timeout(250)

    def time(self) -> float:
        return float(re.match(r"t = ([0-9.]+) s", self.page.locator("#time").text_content()).group(1))

    def close(self):
        self.context.close()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return make_runs(tmp_path_factory.mktemp("runs"))


@pytest.fixture(scope="module")
def single_page(runs, tmp_path_factory):
    return write_view([runs["prioritized"]], tmp_path_factory.mktemp("page") / "view.html")


@pytest.fixture()
def opened(browser, single_page):
    page = Page(browser, single_page)
    page.ready()
    yield page
    page.close()


def test_loads_offline_without_errors_and_draws(opened):
    assert opened.errors == [] and opened.refused == []
    pixels = opened.canvas()
    drawn = np.abs(pixels - BACKGROUND).max(axis=2) > 12
    assert drawn.mean() > 0.02  # the robot, bars and grid, not a blank canvas
    colours = {tuple(c) for c in pixels[drawn][::7] // 16}
    assert len(colours) > 20  # shaded surfaces, not a flat fill


def test_the_scrubber_moves_the_robot_and_the_plot_cursor(opened):
    before = opened.canvas()
    cursors = opened.page.locator(".time-cursor")
    overs = opened.page.locator(".u-over")
    assert cursors.count() == overs.count() >= 4
    opened.scrub(15.0)
    assert opened.time() == pytest.approx(15.0)
    after = opened.canvas()
    assert (np.abs(after - before).max(axis=2) > 40).mean() > 0.002  # the arm moved
    for i in range(overs.count()):
        over, cursor = overs.nth(i).bounding_box(), cursors.nth(i).bounding_box()
        # the x axis spans the run, 0 to 20 s: the cursor sits at 15/20 of the plot's width
        assert (cursor["x"] - over["x"]) / over["width"] == pytest.approx(0.75, abs=0.01)
    assert opened.errors == []


def test_play_advances_time_and_pause_stops_it(opened):
    opened.page.locator("#play").click()
    opened.page.wait_for_timeout(1200)
    opened.page.locator("#play").click()
    t = opened.time()
    assert 0.3 < t < 5.0  # about 1.2 s of run time at 1x on a loaded machine
    opened.page.wait_for_timeout(500)
    assert opened.time() == t
    opened.page.select_option("#speed", "4")
    opened.page.locator("#play").click()
    opened.page.wait_for_timeout(800)
    opened.page.locator("#play").click()
    assert opened.time() - t > 1.2  # 4x: more than 0.8 s of run time in 0.8 s


def test_hovering_a_link_shows_its_closest_pair_distance(opened, runs):
    run = RunFolder.open(runs["prioritized"])
    opened.scrub(12.0)
    k = state_at(run.q.data[:, 0], 12.0)
    names, pairs = run.pairs()
    link = run.scene.pairs[0]["a"]  # the right hand's link in Scenario 1
    # the link's screen position, projected with the page's own camera
    xy = opened.page.evaluate("""(link) => {
        const v = window.hqpView, mesh = v.views[0].shapeMeshes.find((m) => m.userData.link === link);
        const p = mesh.getWorldPosition(new THREE.Vector3()).project(v.camera);
        const r = v.canvas.getBoundingClientRect();
        return [r.left + (p.x + 1) / 2 * r.width, r.top + (1 - p.y) / 2 * r.height];
    }""", link)
    opened.page.mouse.move(*xy)
    opened.page.wait_for_timeout(200)
    tip = opened.page.locator("#tooltip")
    assert tip.is_visible()
    text = tip.inner_text()
    found = re.search(r"closest pair: (\S+), d = ([0-9.]+) mm", text)
    assert found, text
    involved = [i for i, p in enumerate(run.scene.pairs) if link in (p["a"], p["b"])]
    best = min(involved, key=lambda i: pairs[k, i, 0])
    pair = run.scene.pairs[best]
    assert found.group(1) == (pair["b"] if pair["a"] == link else pair["a"])
    assert float(found.group(2)) == pytest.approx(1000 * pairs[k, best, 0], abs=0.02)


def test_two_runs_play_side_by_side_in_sync(browser, runs, tmp_path):
    out = write_view([runs["prioritized"], runs["single"]], tmp_path / "two.html")
    page = Page(browser, out)
    try:
        page.ready()
        assert page.page.locator(".run-label").count() == 2
        for t in (1.7, 3.0, 12.5):
            page.scrub(t)
            shown = page.page.evaluate("() => window.hqpView.views.map((v) => v.k)")
            # every run shows its own last state at or before t (the single-level run ends at 4 s)
            expected = [state_at(RunFolder.open(p).q.data[:, 0], t) for p in (runs["prioritized"], runs["single"])]
            assert shown == expected
        assert page.errors == [] and page.refused == []
    finally:
        page.close()


def test_a_sweep_page_lists_its_rows_and_opens_a_rows_run(browser, tmp_path):
    spec = load_sweep(sweep_file(tmp_path, steps=30, gains=(0.3, 0.5), rhos=(0.05,)))
    sweep = run_sweep(spec, workers=1, figures=False)
    with open(sweep.path / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    out = write_view([sweep.path], tmp_path / "study.html")
    page = Page(browser, out)
    try:
        page.page.wait_for_selector("body[data-ready='1']", timeout=60_000)
        body = page.page.locator("#study-table tbody tr")
        assert body.count() == len(rows) == 2
        assert not page.page.locator("#viewer").is_visible()
        body.nth(1).click()
        page.ready()
        assert page.page.locator("#viewer").is_visible()
        assert rows[1]["id"] in page.page.locator(".run-label").inner_text()
        drawn = np.abs(page.canvas() - BACKGROUND).max(axis=2) > 12
        assert drawn.mean() > 0.02
        body.nth(0).click(modifiers=["Shift"])  # beside the open one
        page.ready()
        labels = page.page.locator(".run-label")
        assert labels.count() == 2 and rows[0]["id"] in labels.nth(1).inner_text()
        box = page.page.locator("#scene").bounding_box()
        for fx in (0.2, 0.5, 0.8):  # hovering the rebuilt stage: its tooltip is still there
            page.page.mouse.move(box["x"] + fx * box["width"], box["y"] + 0.5 * box["height"])
        page.page.wait_for_timeout(100)
        assert page.errors == [] and page.refused == []
    finally:
        page.close()


def test_without_webgl_the_page_says_so_and_the_plots_still_work(browser, runs, tmp_path):
    """Chromium started with WebGL off: the 3D pane explains itself (it was white, the error box
    empty) and the plots, scrubber and time still work."""
    page_path = write_view([runs["prioritized"]], tmp_path / "view.html")
    no_webgl = browser.browser_type.launch(executable_path=_chromium(),
                                           args=[*CHROMIUM_ARGS, "--disable-webgl", "--disable-3d-apis"])
    try:
        page = Page(no_webgl, page_path)
        page.ready()
        message = page.page.locator("#error").text_content()
        assert "3D view unavailable" in message and "WebGL" in message
        assert page.page.locator("#stage").text_content().startswith("3D view unavailable")
        assert page.page.locator(".plot").count() >= 2  # the plots are drawn
        page.scrub(0.1)
        assert page.time() == pytest.approx(0.1, abs=0.011)
        assert not [e for e in page.errors if "WebGL" not in e], page.errors
        page.close()
    finally:
        no_webgl.close()


def test_markers_of_a_plugins_task_are_drawn(browser, runs, tmp_path):
    """scene.json markers (a plugin's task type adds them): a plane at its point nearest the
    origin, facing along its normal, and a point; a marker of an unknown kind is skipped."""
    import hashlib
    import json

    folder = tmp_path / "with-markers"
    shutil.copytree(runs["prioritized"], folder)
    scene = json.loads((folder / "scene.json").read_text())
    scene["markers"] = [{"task": "floor", "kind": "plane", "normal": [0.0, 0.0, -2.0], "offset": -1.0},
                        {"task": "spot", "kind": "point", "position": [0.3, -0.2, 1.1]},
                        {"task": "odd", "kind": "blob"}]
    data = json.dumps(scene).encode()
    (folder / "scene.json").write_bytes(data)
    manifest = json.loads((folder / "manifest.json").read_text())  # the folder's checksums follow the edit
    manifest["files"]["scene.json"] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    page = Page(browser, write_view([folder], tmp_path / "markers.html"))
    try:
        page.ready()
        drawn = page.page.evaluate("""() => window.hqpView.views[0].markerMeshes.map((m) => ({
            name: m.userData.name, position: m.position.toArray(),
            facing: new THREE.Vector3(0, 0, 1).applyQuaternion(m.quaternion).toArray()}))""")
        assert [d["name"] for d in drawn] == ["floor (plane)", "spot (point)"]
        # n . p = offset with n = (0, 0, -2): the plane z = 0.5, its point nearest the origin (0, 0, 0.5)
        assert np.allclose(drawn[0]["position"], [0.0, 0.0, 0.5]) and np.allclose(drawn[0]["facing"], [0, 0, -1])
        assert np.allclose(drawn[1]["position"], [0.3, -0.2, 1.1])
        assert page.errors == [] and page.refused == []
    finally:
        page.close()
