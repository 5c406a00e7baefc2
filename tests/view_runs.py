"""Runs shared by the viewer and video tests, and a decoder of the page's data written apart
from hqpbench.view.payload (base64, zlib, little-endian int16 summed along time)."""

import base64
import json
import re
import zlib
from pathlib import Path

import numpy as np

from hqpbench.experiment import load_experiment, run_experiment

ROOT = Path(__file__).resolve().parents[1]


def make_runs(out: Path, steps: int = 400) -> dict[str, Path]:
    """Scenario 1 prioritized (every step: the size test) and single level (``steps``)."""
    return {
        "prioritized": run_experiment(load_experiment(ROOT / "experiments" / "scenario1_prioritized.yaml"),
                                      out_dir=out, backend="direct").path,
        "single": run_experiment(load_experiment(ROOT / "experiments" / "scenario1_single_level.yaml",
                                                 [("steps", steps)]), out_dir=out, backend="direct").path,
    }


def page_data(html_path: Path) -> dict:
    text = html_path.read_text(encoding="utf-8")
    found = re.search(r'<script type="application/json" id="hqp-data">(.*?)</script>', text, re.S)
    assert found, "no data element in the page"
    return json.loads(found.group(1).replace("<\\/", "</"))


def decode(packed: dict) -> np.ndarray:
    raw = zlib.decompress(base64.b64decode(packed["data"]))
    dtype = {"int16": np.dtype("<i2"), "float32": np.dtype("<f4"), "float64": np.dtype("<f8")}[packed["dtype"]]
    flat = np.frombuffer(raw, dtype=dtype).astype(np.int64 if dtype.kind == "i" else np.float64)
    array = flat.reshape(packed["shape"])
    if packed["delta"]:
        array = np.cumsum(array, axis=0)
        array = (array + 32768) % 65536 - 32768  # the page's Int16Array wraps the same way
    return array


def decoded_poses(run_data: dict, name: str) -> np.ndarray:
    codes = decode(run_data[name]).astype(float)
    grid = run_data["grid"]
    out = np.empty_like(codes)
    out[..., :3] = grid["offset"] + grid["scale"] * codes[..., :3]
    out[..., 3:] = codes[..., 3:] / 32767
    return out
