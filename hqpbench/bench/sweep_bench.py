"""Sweep throughput: the same short variants run one after the other and on the local pool.

``hqpbench bench sweep`` writes a temporary sweep of ``variants`` variants of a shipped
experiment (``steps`` steps each, one gain varied so that every variant is distinct) and runs it
three ways in one session, so the ratios are comparable on a noisy machine:

- sequential without the run cache (every variant loads the robot and builds its solver),
- sequential with the run cache (what one worker does),
- the local process pool with ``workers`` processes (the default engine).

Per-variant overhead is the wall time per variant minus the time its steps took (the run
folder's own timing), that is loading, building, writing and reading back the folder.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from ..run_folder import RunFolder


def _sweep_file(folder: Path, experiment: str, variants: int, steps: int, backend: str) -> Path:
    gains = [float(g) for g in np.linspace(0.3, 0.7, variants)]
    doc = {"name": "bench", "experiment": experiment, "set": {"steps": steps, "solver.backend": backend},
           "parameters": {"levels[0].tasks[0].gain": {"values": gains}},
           "metrics": {"reach": {"series": "tasks", "column": "reaching", "reduce": "final"}},
           "output": {"dir": str(folder)}}
    path = folder / "bench_sweep.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _steps_seconds(folder: Path) -> float:
    total = 0.0
    for run in sorted((folder / "runs").glob("*/*/")):
        timing = RunFolder.open(run).timing
        total += float(np.sum(timing["total"]))
    return total


def run_sweep_benchmark(variants: int = 32, steps: int = 50, workers: int = 2, backend: str = "direct",
                        experiment: str | None = None) -> dict:
    from ..experiment.shipped import experiment_path
    from ..study import load_sweep, run_sweep
    from ..study import worker as study_worker
    from ..study.engine import make_engine

    experiment = str(experiment_path(experiment or "scenario1_prioritized"))
    out = {"variants": variants, "steps": steps, "workers": workers, "backend": backend, "modes": {}}
    with tempfile.TemporaryDirectory(prefix="hqpbench-bench-sweep-") as tmp:
        spec = load_sweep(_sweep_file(Path(tmp), experiment, variants, steps, backend))
        modes = {"sequential, no cache": (1, False), "sequential, cache": (1, True), f"pool of {workers}": (workers,
                                                                                                          True)}
        for name, (n, cache) in modes.items():
            original = study_worker.worker_cache
            if not cache:  # a new cache per variant: load and compile every time
                from ..experiment.cache import RunCache

                study_worker.worker_cache = RunCache
            try:
                t0 = time.perf_counter()
                engine = make_engine(n)
                started = time.perf_counter() - t0
                try:
                    t1 = time.perf_counter()
                    result = run_sweep(spec, parent=tmp, figures=False, engine=engine)
                    sweep = time.perf_counter() - t1
                finally:
                    engine.close()
            finally:
                study_worker.worker_cache = original
            inside = _steps_seconds(result.path)
            out["modes"][name] = {"wall_s": started + sweep, "start_s": started, "sweep_s": sweep,
                                  "completed": result.counts.get("completed", 0),
                                  "per_variant_ms": (started + sweep) / variants * 1e3,
                                  "overhead_ms": (sweep - inside) / variants * 1e3 if n == 1 else None,
                                  "steps_s": inside}
    base = out["modes"]["sequential, cache"]["wall_s"]
    base_sweep = out["modes"]["sequential, cache"]["sweep_s"]
    for m in out["modes"].values():
        m["speedup_vs_sequential"] = base / m["wall_s"]
        m["speedup_started_pool"] = base_sweep / m["sweep_s"]
    return out


def format_report(result: dict) -> str:
    lines = [f"{result['variants']} variants of {result['steps']} steps ({result['backend']} backend); speed-ups "
             "against sequential with the cache, measured in this session",
             f"  {'mode':<24}{'start s':>8}{'sweep s':>9}{'per variant ms':>16}{'overhead ms':>13}"
             f"{'speed-up':>10}{'started':>9}{'done':>6}"]
    for name, m in result["modes"].items():
        overhead = "" if m["overhead_ms"] is None else f"{m['overhead_ms']:.1f}"
        lines.append(f"  {name:<24}{m['start_s']:>8.2f}{m['sweep_s']:>9.2f}{m['per_variant_ms']:>16.1f}"
                     f"{overhead:>13}{m['speedup_vs_sequential']:>10.2f}{m['speedup_started_pool']:>9.2f}"
                     f"{m['completed']:>6}")
    lines.append("  speed-up: start and sweep; started: the sweep alone, on a pool already started. overhead: "
                 "per variant, beyond its steps")
    return "\n".join(lines)
