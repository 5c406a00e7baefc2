"""A sweep's figure reads at two columns' width: panels wrapped in rows, log colours where a
metric spans decades, a constant metric said to be constant rather than drawn as a range."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
from matplotlib.colors import LogNorm

from hqpbench.study.results_figures import HEATMAP_COLUMNS, _color_scale, _short, sweep_figures


def test_decades_get_a_log_scale_a_constant_says_so_and_a_narrow_range_stays_linear():
    norm, note = _color_scale(np.array([1e-5, 3e-4, 2e-2, 7e-2]))
    assert isinstance(norm, LogNorm) and note == "log scale"
    norm, note = _color_scale(np.full(6, 2.0))
    assert note == "constant: 2"
    norm, note = _color_scale(np.array([1.8, 2.0, 2.2]))
    assert note is None and not isinstance(norm, LogNorm) and (norm.vmin, norm.vmax) == (1.8, 2.2)
    norm, note = _color_scale(np.array([-1e-3, 1.0]))  # a sign change: never a log scale
    assert not isinstance(norm, LogNorm)


def test_cells_show_few_characters():
    assert [_short(v) for v in (100.0, 2.0, 0.000316, 0.0708, -0.005)] == ["100", "2", "0.00032", "0.071", "-0.005"]


def test_five_metrics_wrap_into_rows_within_two_columns(tmp_path):
    rows, k = {}, 0
    for a in (0.1, 0.2, 0.5, 1.0, 2.0):
        for b in (0.01, 0.02, 0.05, 0.1):
            rows[k] = {"variant": k, "status": "completed", "params": {"gain": a, "d_min": b},
                       "metrics": {f"m{i}": (i + 1) * a * b for i in range(5)}}
            k += 1
    spec = SimpleNamespace(parameters=[SimpleNamespace(key="gain", log=False), SimpleNamespace(key="d_min", log=False)],
                           metrics=[SimpleNamespace(name=f"m{i}") for i in range(5)], sample="grid", name="five")
    paths = sweep_figures(SimpleNamespace(rows=rows, path=Path(tmp_path)), spec)
    from PIL import Image

    width, height = Image.open(paths[0]).size
    dpi = 300
    assert width / dpi <= 2 * 3.6 and height < width  # rows of at most HEATMAP_COLUMNS panels, not a strip
    assert HEATMAP_COLUMNS == 3
