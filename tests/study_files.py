"""Small sweep and tuning files for the study tests (short variants of the shipped scenarios)."""

from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
SCENARIO1 = str(ROOT / "experiments" / "scenario1_prioritized.yaml")
SCENARIO2 = str(ROOT / "experiments" / "scenario2.yaml")
SERIES = ("q", "qdot", "tasks", "margins", "levels", "shapes", "frames")  # timing differs run to run

METRICS = {"reach": {"series": "tasks", "column": "reaching", "reduce": "final"},
           "gaze": {"series": "tasks", "column": "gaze", "reduce": "min"},
           "shaky": {"series": "qdot", "column": "all", "reduce": "total_variation"},
           "steps": {"run": "steps"}}


def write(folder: Path, name: str, doc: dict) -> Path:
    doc = {"name": name, "output": {"dir": str(folder / "out")}, **doc}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def sweep_file(folder: Path, steps: int = 20, gains=(0.3, 0.5), rhos=(0.05, 0.1), name="small") -> Path:
    return write(folder, name, {
        "experiment": SCENARIO1, "set": {"steps": steps, "solver.backend": "direct"},
        "parameters": {"levels[0].tasks[0].gain": list(gains), "levels[0].rho": list(rhos)},
        "metrics": METRICS})


def series_bytes(run_folder: Path) -> dict[str, bytes]:
    return {name: (run_folder / "series" / f"{name}.bin").read_bytes() for name in SERIES}
