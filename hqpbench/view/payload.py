"""What the browser page draws, read from a run folder and packed small.

Poses are quantised to int16 (positions on one grid per run, 65535 steps over the run's
extent: about 0.03 mm for a 2 m scene; quaternion components to 1/32767), differenced along
time and deflated, so a 2000-step humanoid run with its 33 collision pairs packs to a few
hundred kB. The page inflates them with the browser's own ``DecompressionStream``.
"""

from __future__ import annotations

import base64
import zlib
from pathlib import Path

import numpy as np

from ..exceptions import RunFolderError
from ..run_folder import RunFolder
from ..run_folder.derived import tracking
from ..thresholds import VIOLATION_TOL

MAX_FRAMES = 4000  # states kept for the page; longer runs are thinned evenly (plots included)
INT16 = 32767


def pack(array: np.ndarray, delta: bool = False) -> dict:
    """{dtype, shape, data}: little-endian bytes (int16 ones differenced along axis 0 when
    ``delta``, wrapping like the page's Int16Array sums), deflated, base64."""
    array = np.ascontiguousarray(array)
    if delta and len(array):
        array = array.copy()
        with np.errstate(over="ignore"):
            array[1:] = np.diff(array, axis=0)  # int16 arithmetic wraps; the page's cumulative sum wraps back
    dtype = {np.dtype(np.int16): "int16", np.dtype(np.float32): "float32", np.dtype(np.float64): "float64"}[array.dtype]
    raw = array.astype(array.dtype.newbyteorder("<"), copy=False).tobytes()
    return {"dtype": dtype, "shape": list(array.shape), "delta": bool(delta),
            "data": base64.b64encode(zlib.compress(raw, 9)).decode("ascii")}


def unpack(packed: dict) -> np.ndarray:
    """The inverse of :func:`pack` (the page does the same in JavaScript)."""
    dtype = {"int16": "<i2", "float32": "<f4", "float64": "<f8"}[packed["dtype"]]
    array = np.frombuffer(zlib.decompress(base64.b64decode(packed["data"])), dtype=dtype).reshape(packed["shape"])
    if packed["delta"]:
        array = np.cumsum(array, axis=0, dtype=np.int16)
    return array


class Grid:
    """The int16 grid of a run's positions: value = offset + scale * code."""

    def __init__(self, positions: np.ndarray):
        finite = positions[np.isfinite(positions)] if positions.size else np.zeros(1)
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
        self.offset = 0.5 * (lo + hi)
        self.scale = max(hi - lo, 1e-6) / (2 * INT16)

    def codes(self, values: np.ndarray) -> np.ndarray:
        return np.clip(np.rint((values - self.offset) / self.scale), -INT16, INT16).astype(np.int16)

    def as_dict(self) -> dict:
        return {"offset": self.offset, "scale": self.scale}


def _poses(grid: Grid, poses: np.ndarray) -> dict:
    """(states, n, 7) poses: positions on the grid, quaternions in 1/32767."""
    codes = np.empty(poses.shape, dtype=np.int16)
    codes[..., :3] = grid.codes(poses[..., :3])
    codes[..., 3:] = np.clip(np.rint(poses[..., 3:] * INT16), -INT16, INT16).astype(np.int16)
    return pack(codes, delta=True)


def _series(t: np.ndarray, columns: dict[str, np.ndarray]) -> dict:
    return {"t": pack(t.astype(np.float32)),
            "columns": [{"label": label, "values": pack(np.asarray(v, dtype=np.float32))}
                        for label, v in columns.items()]}


def _thin(count: int, max_frames: int) -> np.ndarray:
    if count <= max_frames:
        return np.arange(count)
    return np.unique(np.rint(np.linspace(0, count - 1, max_frames)).astype(int))


def _mesh(shape: dict) -> dict | None:
    """A collision mesh's triangles (Wavefront OBJ only), scaled, if the file is still there."""
    path = shape.get("mesh")
    if not path or not Path(path).is_file() or Path(path).suffix.lower() != ".obj":
        return None
    vertices, faces = [], []
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.startswith("v "):
                vertices.append([float(v) for v in line.split()[1:4]])
            elif line.startswith("f "):
                idx = [int(p.split("/")[0]) for p in line.split()[1:]]
                idx = [i - 1 if i > 0 else len(vertices) + i for i in idx]
                faces.extend([idx[0], idx[j], idx[j + 1]] for j in range(1, len(idx) - 1))
    if not vertices or not faces:
        return None
    v = np.asarray(vertices, dtype=np.float32) * np.asarray(shape.get("scale", (1, 1, 1)), dtype=np.float32)
    return {"positions": pack(v), "index": pack(np.asarray(faces, dtype=np.int16))} if len(v) <= INT16 else None


def run_payload(run: RunFolder, label: str | None = None, max_frames: int = MAX_FRAMES) -> dict:
    """Everything the page shows of one run: scene, poses, pair distances, plots."""
    scene = run.scene
    if scene is None:
        raise RunFolderError(f"{run.path}: format 1 has no scene; rerun the experiment with this hqpbench")
    shape_names, shapes = run.poses("shapes")
    frame_names, frames = run.poses("frames")
    pair_names, pairs = run.pairs()
    keep = _thin(len(shapes), max_frames)
    t = run.q.data[:, 0]
    positions = [shapes[..., :3].ravel(), frames[..., :3].ravel(), pairs[..., 1:].ravel()]
    positions += [np.asarray(o["position"], dtype=float) for o in scene.obstacles]
    grid = Grid(np.concatenate(positions))
    pair_data = None
    if pair_names:
        d = pairs[keep, :, 0]
        d_scale = max(float(np.nanmax(np.abs(d))), 1e-6) / INT16
        codes = np.empty((len(keep), len(pair_names), 7), dtype=np.int16)
        codes[..., 0] = np.clip(np.rint(d / d_scale), -INT16, INT16)
        codes[..., 1:] = grid.codes(pairs[keep, :, 1:])
        pair_data = {"names": pair_names, "distance_scale": d_scale, "data": pack(codes, delta=True)}
    shapes_out = []
    for shape in scene.shapes:
        out = {k: shape[k] for k in ("name", "link", "type", "group", "radius", "length", "half_extents")
               if k in shape}
        if shape["type"] == "mesh":
            out["mesh"] = _mesh(shape)
        shapes_out.append(out)

    steps = len(run.qdot.data)
    plots = [{"title": "task residuals", "unit": "each task's own unit (m, rad, m^2 ...)",
              "series": _series(t[keep], {c: run.tasks[c][keep] for c in run.tasks.header[1:]})}]
    margins = run.margins
    if len(margins.header) > 1:
        title = f"inequality margins (room left; violated below -{VIOLATION_TOL:g})"
        plots.append({"title": title, "unit": "task units",
                      "series": _series(t[keep], {c: margins[c][keep] for c in margins.header[1:]})})
    if pair_names:
        closest = np.nanmin(pairs[keep, :, 0], axis=1)
        d_min = scene.d_min
        plots.append({"title": "closest collision pair", "unit": "m",
                      "series": _series(t[keep], {"distance": closest, "d_min": np.full(len(keep), d_min)})})
    error = tracking(run) if steps else None
    if error is not None:  # a closed loop: how far the joints were from their commands
        step_keep = keep[keep < steps]
        largest = error.largest()[step_keep]
        plots.append({"title": "tracking error |measured - commanded|, largest over the joints", "unit": "rad",
                      "series": _series(t[step_keep], {"tracking error": largest})})
    if steps:
        step_keep = keep[keep < steps]
        lv = run.levels
        values = {c.split(":", 1)[1]: lv[c][step_keep] for c in lv.header if c.startswith("value:")}
        saturated = {c.split(":", 1)[1]: lv[c][step_keep] for c in lv.header if c.startswith("saturated:")}
        plots.append({"title": "level optimal values", "unit": "", "series": _series(t[step_keep], values)})
        plots.append({"title": "saturated inequality rows", "unit": "rows", "series": _series(t[step_keep], saturated)})
    return {
        "name": label or run.name,
        "path": str(run.path),
        "status": run.status,
        "dt": run.dt,
        "steps": steps,
        "t": pack(t[keep].astype(np.float64)),  # exact: the scrubber picks states by time
        "grid": grid.as_dict(),
        "scene": {"robot": scene.robot, **{k: list(getattr(scene, k)) for k in ("obstacles", "targets", "gaze",
                                                                                   "vision_fields", "frames")},
                  "shapes": shapes_out, "pairs": list(scene.pairs), "markers": list(scene.markers)},
        "shape_names": shape_names,
        "frame_names": frame_names,
        "shapes": _poses(grid, shapes[keep]),
        "frames": _poses(grid, frames[keep]),
        "pairs": pair_data,
        "plots": plots,
        "duration": float(t[-1]) if len(t) else 0.0,
        "thinned": bool(len(keep) < len(shapes)),
        "frames_kept": int(len(keep)),
    }
