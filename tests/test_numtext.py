"""Numbers in the tables people read: exact, and as short as exactness allows."""

import subprocess
import sys

import numpy as np
import pytest

from hqpbench.numtext import exact, step_times


def test_exact_text_reads_back_to_the_same_double_and_is_never_longer_than_17_digits():
    rng = np.random.default_rng(0)
    values = np.concatenate([rng.standard_normal(2000) * 10.0 ** rng.integers(-300, 300, 2000),
                             [0.05, 0.1 + 0.2, 8.72, 1e-8, -0.0, 0.0, 5e-324, np.inf, -np.inf]])
    for v in values:
        text = exact(v)
        assert np.float64(float(text)).tobytes() == np.float64(v).tobytes(), (v, text)
        if np.isfinite(v) and v != 0:
            digits = len(text.lower().split("e")[0].replace("-", "").replace(".", "").strip("0"))
            assert digits <= 17
            if digits > 1:  # the shortest: one significant digit fewer no longer reads back to v
                assert float(format(v, f".{digits - 1}g")) != v, (v, text)
    assert exact(0.05) == "0.05" and exact(8.72) == "8.72" and exact(float("nan")) == "nan"


@pytest.mark.parametrize("dt", [0.01, 0.005, 0.001, 0.1, 1e-05, 0.02])
def test_step_times_print_as_written(dt):
    t = step_times(100_000, dt)
    decimals = len(format(dt, "f").rstrip("0").split(".")[1])
    expected = [round(k * dt, decimals) for k in range(0, 100_000, 997)]
    assert t[::997].tolist() == expected
    assert np.max(np.abs(t - np.arange(100_000) * dt)) <= 1e-9 * 100_000 * dt  # the same times, only rounded


def test_a_run_folders_csv_has_no_binary_noise(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hqpbench.cli", "run", "scenario1_prioritized", "--set",
                          "steps=720", "--backend", "direct", "--quiet", "-o", str(tmp_path)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    (run,) = tmp_path.iterdir()
    lines = (run / "margins.csv").read_text().splitlines()
    times = [line.split(",")[0] for line in lines[1:]]
    assert times[714] == "7.14"  # k dt, not 7.140000000000001
    for line in lines[1:50]:
        for cell in line.split(","):
            assert cell == exact(float(cell)), cell  # the shortest exact text
    assert "0.0099999999999999898" not in (run / "margins.csv").read_text()  # '%.17g' of 0.00999999999999999
