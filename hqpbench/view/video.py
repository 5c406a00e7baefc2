"""``hqpbench video``: an MP4 (or a small looping GIF) of one or several runs side by side.

Frames are rendered headless by PyBullet's software renderer from the recorded poses (the
snapshots' ``RenderedScene``: primitive shapes, the robot is never loaded), one per 1/fps of
run time, with the time and each run's main residuals (in a closed loop its tracking error
too) written under the picture. The MP4 is encoded by the ffmpeg binary that the
``imageio-ffmpeg`` wheel carries (nothing downloaded).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .._c_output import c_output_silenced
from ..exceptions import MissingDependencyError, RunFolderError
from ..plots.snapshots import IMAGE, RenderedScene
from ..run_folder import RunFolder

log = logging.getLogger(__name__)
BAR = 64  # [px] of text under the picture (a multiple of 16: H.264 macroblocks)
MAX_RESIDUALS = 3  # residuals written per run: the tasks whose residual is not zero all along
GIF_FPS = 10
GIF_SCALE = 0.5


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Run times of the video frames: 0, 1/fps, ... up to the run's end (inclusive)."""
    count = int(np.floor(duration * fps + 1e-9)) + 1
    return np.arange(count) / fps


def state_at(t: np.ndarray, time: float) -> int:
    """The last recorded state at or before ``time`` (the run's own times ``t``)."""
    return int(min(len(t) - 1, max(0, np.searchsorted(t, time + 1e-9, side="right") - 1)))


def main_residuals(run: RunFolder) -> list[str]:
    """The tasks worth reading under the picture: equality tasks whose residual reaches at least
    1e-3 of the largest one (the reaching and the gaze, not feet held to 1e-5), largest first."""
    tasks = run.tasks
    kinds = run.record.task_rows("kind")
    peak = {c: float(np.nanmax(np.abs(tasks[c]))) if len(tasks[c]) else 0.0 for c in tasks.header[1:]
            if kinds.get(c) != "inequality"}
    top = max(peak.values(), default=0.0)
    chosen = sorted((c for c, v in peak.items() if v > 0 and v >= 1e-3 * top), key=lambda c: -peak[c])
    return chosen[:MAX_RESIDUALS]


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one bitmap size
        return ImageFont.load_default()


def tracking_by_state(run: RunFolder) -> np.ndarray | None:
    """A closed-loop run's largest |measured - commanded| over the joints at each state (the
    step that reached it; nan at q_0 and where nothing was measured); None in open loop."""
    from ..run_folder.derived import tracking

    found = tracking(run)
    if found is None:
        return None
    out = np.full(len(run.q.data), np.nan)
    largest = found.largest()
    out[1:1 + len(largest)] = largest
    return out


def caption(run: RunFolder, k: int, residuals: list[str], tracking: np.ndarray | None = None) -> list[str]:
    """The lines under a run's picture at state k: its main residuals, and in a closed loop the
    tracking error of the step that reached it."""
    lines = [f"{name}: {run.tasks[name][k]:.4g}" for name in residuals]
    if tracking is not None and k < len(tracking) and np.isfinite(tracking[k]):
        lines.append(f"tracking error: {tracking[k]:.3g} rad")
    return lines


class _Panel:
    """One run: its renderer, its times, the residuals written under it."""

    def __init__(self, run: RunFolder, label: str):
        self.run, self.label = run, label
        with c_output_silenced((1, 2)):
            self.scene = RenderedScene(run)
        self.t = run.q.data[:, 0]
        self.residuals = main_residuals(run)
        self.tracking = tracking_by_state(run)

    def image(self, time: float) -> tuple[np.ndarray, list[str], np.ndarray]:
        k = state_at(self.t, time)
        self.scene.place(k)
        image = self.scene.image()
        text = [self.label] + caption(self.run, k, self.residuals, self.tracking)
        marks = self.scene.project(self.scene.targets) if self.scene.targets else np.zeros((0, 2))
        return image, text, marks

    def close(self) -> None:
        self.scene.close()


def compose(images, texts, time: float, marks=None) -> np.ndarray:
    """The pictures side by side, a bar of text under each, the time at the right; ``marks``:
    per picture the pixels of the targets, ringed (once reached, the hand hides the sphere)."""
    from PIL import Image, ImageDraw

    width = IMAGE[0] * len(images)
    canvas = Image.new("RGB", (width, IMAGE[1] + BAR), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    big, small = _font(16), _font(13)
    for i, (image, text) in enumerate(zip(images, texts)):
        x = i * IMAGE[0]
        canvas.paste(Image.fromarray(image), (x, 0))
        draw.text((x + 8, IMAGE[1] + 4), text[0], fill=(20, 20, 20), font=big)
        draw.text((x + 8, IMAGE[1] + 24), "   ".join(text[1:]), fill=(60, 60, 60), font=small)
        for u, v in (marks[i] if marks is not None else ()):
            draw.ellipse((x + u - 9, v - 9, x + u + 9, v + 9), outline=(26, 178, 51), width=2)
    # in the bar, not over the picture: a GIF frame stores only the box that changed
    draw.text((width - 8, IMAGE[1] + 4), f"t = {time:6.2f} s", fill=(20, 20, 20), font=big, anchor="ra")
    return np.asarray(canvas)


def write_video(paths, out: str | Path | None = None, fps: float = 30.0, gif: bool = False,
                progress: Callable[[int, int], None] | None = None) -> Path:
    """Render the runs of ``paths`` side by side to an MP4 (``gif``: a small looping GIF)."""
    if not (np.isfinite(fps) and 0 < fps <= 120):
        raise ValueError(f"fps {fps!r}: expected a frame rate in (0, 120]")
    runs = [RunFolder.open(p) for p in paths]
    for run in runs:
        if run.scene is None:
            raise RunFolderError(f"{run.path}: format 1 has no scene; rerun the experiment with this hqpbench")
    names = [run.name for run in runs]
    out = Path(out) if out is not None else Path(paths[0]) / ("run.gif" if gif else "run.mp4")
    rate = min(fps, GIF_FPS) if gif else fps
    duration = max(float(run.q.data[-1, 0]) for run in runs)
    times = frame_times(duration, rate)
    panels = []
    try:
        panels = [_Panel(run, name) for run, name in zip(runs, names)]
        frames = _frames(panels, times, progress)
        out.parent.mkdir(parents=True, exist_ok=True)
        (_write_gif if gif else _write_mp4)(frames, out, rate)
    finally:
        for panel in panels:
            panel.close()
    log.info("wrote %s (%d frames at %g fps)", out, len(times), rate)
    return out


def _frames(panels, times, progress):
    for i, time in enumerate(times):
        rendered = [panel.image(time) for panel in panels]
        yield compose([r[0] for r in rendered], [r[1] for r in rendered], time, [r[2] for r in rendered])
        if progress is not None:
            progress(i + 1, len(times))


def _write_mp4(frames, out: Path, fps: float) -> None:
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (the ffmpeg binary)
    except ImportError as exc:
        raise MissingDependencyError(f"the video needs imageio and imageio-ffmpeg ({exc}); "
                                     "pip install imageio-ffmpeg") from None
    part = out.with_name(out.stem + ".part" + out.suffix)
    writer = imageio.get_writer(part, fps=fps, codec="libx264", quality=7, pixelformat="yuv420p",
                                macro_block_size=16, ffmpeg_log_level="error")
    try:
        for frame in frames:
            writer.append_data(frame)
    finally:
        writer.close()
    part.replace(out)


def _write_gif(frames, out: Path, fps: float) -> None:
    from PIL import Image

    images = []
    for frame in frames:
        image = Image.fromarray(frame)
        size = (int(image.width * GIF_SCALE), int(image.height * GIF_SCALE))
        images.append(image.resize(size, Image.LANCZOS).quantize(colors=96, method=Image.Quantize.MEDIANCUT))
    part = out.with_name(out.stem + ".part" + out.suffix)
    images[0].save(part, format="GIF", save_all=True, append_images=images[1:], duration=int(round(1000 / fps)),
                   loop=0, optimize=True)
    part.replace(out)
