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

import csv
import os
import tempfile
import threading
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


POOL_FILES = ("bench_sweep_50.json", "bench_sweep_200.json")  # docs/data: the pool table of docs/studies.md


def pool_docs_table(docs: list[dict]) -> str:
    """docs/studies.md's pool table, from files ``bench sweep -o`` wrote (one row a file)."""
    from .machine import describe
    from .table import markdown

    rows = []
    for doc in docs:
        r = doc["result"]
        modes = r["modes"]
        pool = next(v for k, v in modes.items() if k.startswith("pool"))
        rows.append([f"{r['variants']} x {r['steps']}",
                     *[f"{modes[k]['per_variant_ms']:.0f} ms ({modes[k]['overhead_ms']:.0f} ms overhead)"
                       for k in ("sequential, no cache", "sequential, cache")],
                     f"{pool['speedup_vs_sequential']:.2f}x", f"{pool['speedup_started_pool']:.2f}x"])
    lines = [f"- `{doc['command']}` ({describe(doc['machine'])})" for doc in docs] + [""]
    workers = docs[0]["result"]["workers"]
    lines.append(markdown(["variants x steps", "sequential, a new robot and solver per variant",
                           "sequential, cached (one worker)", f"pool of {workers}, started and run",
                           "pool, sweep alone"], rows))
    return "\n".join(lines)


# -- at scale -----------------------------------------------------------------------------------
def _rss() -> int:
    """This process's resident memory [bytes] (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


class _PeakMemory:
    """The peak of the client's resident memory while a sweep runs (sampled every 20 ms)."""

    def __init__(self):
        self.peak, self._stop = _rss(), threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self):
        while not self._stop.wait(0.02):
            self.peak = max(self.peak, _rss())

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, _rss())


def _folder_bytes(path: Path) -> tuple[int, int]:
    """(apparent size, allocated on disk) of every file under ``path``."""
    size = disk = 0
    for root, _, files in os.walk(path):
        for name in files:
            st = os.lstat(os.path.join(root, name))
            size += st.st_size
            disk += st.st_blocks * 512
    return size, disk


def _table(path: Path) -> list[dict]:
    """The results table without what differs from run to run (timing, host, folder names)."""
    with open(path / "results.csv") as f:
        return [{k: v for k, v in row.items() if k not in ("seconds", "run")} for row in csv.DictReader(f)]


def _scale_sweep_file(folder: Path, experiment: str, variants: int, steps: int, backend: str, store: str) -> Path:
    # a random sample over two parameters: every variant distinct, any count
    doc = {"name": f"scale{variants}", "experiment": experiment,
           "set": {"steps": steps, "solver.backend": backend}, "store": store,
           "parameters": {"levels[0].tasks[0].gain": {"range": [0.2, 1.0]}, "levels[0].rho": {"range": [0.01, 0.3]}},
           "sample": "random", "samples": variants, "seed": 0,
           # metrics every experiment has (any shipped one can be measured)
           "metrics": {"steps": {"run": "steps"},
                       "shaky": {"series": "qdot", "column": "all", "reduce": "total_variation"}},
           "output": {"dir": str(folder)}}
    path = folder / f"scale{variants}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _scheduler_rss(engine) -> int | None:
    def rss():
        import psutil

        return psutil.Process().memory_info().rss

    try:
        return int(engine.client.run_on_scheduler(rss))
    except Exception:  # noqa: BLE001 - a report, not a requirement
        return None


class _DaskProcesses:
    """A scheduler and ``workers`` one-thread workers as separate processes on localhost, as
    `dask scheduler` and `dask worker` start them (so the scheduler's memory is its own)."""

    def __init__(self, folder: Path, workers: int, timeout: float = 60.0):
        import subprocess
        import sys

        from ..exceptions import StudyEngineError
        from ..study.engine import scheduler_file_address

        file = folder / "scheduler.json"
        dask = [sys.executable, "-m", "dask"]
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.procs = [subprocess.Popen([*dask, "scheduler", "--scheduler-file", str(file), "--host", "127.0.0.1",
                                        "--port", "0", "--dashboard-address", ":0", "--no-show"], **quiet)]
        try:
            self.address = scheduler_file_address(file, timeout)
        except StudyEngineError:
            self.close()
            raise StudyEngineError(f"the local Dask scheduler did not start within {timeout:g} s") from None
        self.procs.append(subprocess.Popen([*dask, "worker", "--scheduler-file", str(file), "--nthreads", "1",
                                            "--nworkers", str(workers), "--no-dashboard"], **quiet))
        from distributed import Client

        with Client(self.address, timeout=timeout) as client:
            client.wait_for_workers(workers, timeout=timeout)

    def close(self):
        for p in self.procs[::-1]:
            p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except Exception:  # noqa: BLE001 - subprocess.TimeoutExpired
                p.kill()


def run_scale_benchmark(counts=(100, 300, 1000), steps: int = 50, workers: int = 2, store: str = "series",
                        backend: str = "direct", scheduler: str | None = None, experiment: str | None = None,
                        on_sweep=None) -> dict:
    """Sweeps of ``counts`` variants on one started engine (the local pool, or ``scheduler``:
    an address or "local" for a Dask cluster of ``workers`` processes started here): variants
    per second, the client's peak resident memory, the folder's size, tasks in flight, and for
    Dask the scheduler's memory and whether its table equals the pool's."""
    from ..experiment.shipped import experiment_path
    from ..study import load_sweep, run_sweep
    from ..study.engine import DaskEngine, LocalEngine

    experiment = str(experiment_path(experiment or "scenario1_prioritized"))
    if scheduler is not None:
        try:
            import distributed  # noqa: F401
        except ImportError as exc:
            from ..exceptions import MissingDependencyError

            raise MissingDependencyError(f"--scheduler needs Dask distributed: pip install 'hqpbench[cluster]' "
                                         f"({exc})") from None
    from .machine import machine

    out = {"benchmark": "sweep at scale", "machine": machine(), "experiment": Path(experiment).stem, "steps": steps,
           "workers": workers, "store": store, "backend": backend,
           "engine": "local pool" if scheduler is None else f"dask {scheduler}", "sweeps": []}
    cluster = None
    with tempfile.TemporaryDirectory(prefix="hqpbench-bench-scale-") as tmp:
        if scheduler == "local":
            cluster = _DaskProcesses(Path(tmp), workers)
            scheduler = cluster.address
        t0 = time.perf_counter()
        engine = LocalEngine(workers) if scheduler is None else DaskEngine(scheduler)
        out["start_s"] = time.perf_counter() - t0
        try:
            # a first small sweep, not reported: imports and the workers' first variants (robot,
            # solver) are not the sweep's growth
            run_sweep(load_sweep(_scale_sweep_file(Path(tmp), experiment, 2 * engine.slots, steps, backend, store)),
                      parent=Path(tmp) / "warm-up", figures=False, engine=engine)
            for n in counts:
                spec = load_sweep(_scale_sweep_file(Path(tmp), experiment, n, steps, backend, store))
                with _PeakMemory() as memory:
                    t1 = time.perf_counter()
                    result = run_sweep(spec, parent=tmp, figures=False, engine=engine)
                    wall = time.perf_counter() - t1
                size, disk = _folder_bytes(result.path)
                row = {"variants": n, "completed": result.counts.get("completed", 0), "wall_s": wall,
                       "variants_per_s": n / wall, "client_peak_rss_mb": memory.peak / 2**20,
                       "folder_mb": size / 2**20, "folder_disk_mb": disk / 2**20,
                       "per_variant_kb": size / n / 1024, "in_flight_peak": result.in_flight,
                       "in_flight_limit": 2 * engine.slots}
                if scheduler is not None:
                    row["scheduler_rss_mb"] = (_scheduler_rss(engine) or 0) / 2**20
                    row["table"] = _table(result.path)
                out["sweeps"].append(row)
                if on_sweep is not None:
                    on_sweep(row)
        finally:
            engine.close()
            if cluster is not None:
                cluster.close()
        if scheduler is not None:  # the same variants on the local pool: the same table?
            pool = LocalEngine(workers)
            try:
                for row in out["sweeps"]:
                    spec = load_sweep(_scale_sweep_file(Path(tmp), experiment, row["variants"], steps, backend, store))
                    result = run_sweep(spec, parent=Path(tmp) / "pool", figures=False, engine=pool)
                    row["same_table_as_pool"] = _table(result.path) == row.pop("table")
            finally:
                pool.close()
    sweeps = out["sweeps"]
    if len(sweeps) >= 2:
        a, b = sweeps[-2], sweeps[-1]
        out["client_rss_growth"] = b["client_peak_rss_mb"] / a["client_peak_rss_mb"] - 1.0
        out["disk_per_variant_ratio"] = b["per_variant_kb"] / a["per_variant_kb"]
    return out


def format_scale_report(result: dict) -> str:
    from .machine import describe

    lines = [f"sweeps of {result['steps']} steps a variant, store {result['store']}, on the {result['engine']} "
             f"({result['workers']} workers, started in {result['start_s']:.2f} s), {describe(result['machine'])}",
             f"  {'variants':>8}{'done':>6}{'wall s':>8}{'variants/s':>11}{'client MB':>10}{'folder MB':>10}"
             f"{'kB/variant':>11}{'in flight':>10}" + (f"{'sched. MB':>10}{'= pool':>7}"
                                                         if "dask" in result["engine"] else "")]
    for r in result["sweeps"]:
        line = (f"  {r['variants']:>8}{r['completed']:>6}{r['wall_s']:>8.1f}{r['variants_per_s']:>11.2f}"
                f"{r['client_peak_rss_mb']:>10.1f}{r['folder_mb']:>10.2f}{r['per_variant_kb']:>11.1f}"
                f"{str(r['in_flight_peak']) + '/' + str(r['in_flight_limit']):>10}")
        if "scheduler_rss_mb" in r:
            line += f"{r['scheduler_rss_mb']:>10.1f}{('yes' if r.get('same_table_as_pool') else 'no'):>7}"
        lines.append(line)
    if "client_rss_growth" in result:
        a, b = result["sweeps"][-2]["variants"], result["sweeps"][-1]["variants"]
        lines.append(f"  client peak memory from {a} to {b} variants: {result['client_rss_growth']:+.1%}; "
                     f"size per variant {result['disk_per_variant_ratio']:.2f}x")
    lines.append("  client MB: the peak resident memory of this process during the sweep; in flight: the most "
                 "variants submitted at once / the limit (2 x workers)")
    return "\n".join(lines)


#: the files docs/studies.md shows, in its order (docs/data/)
SCALE_FILES = ("sweep_scale_series.json", "sweep_scale_metrics.json", "sweep_scale_full.json",
               "sweep_scale_dask.json", "sweep_scale_scenario2_full.json", "sweep_scale_scenario2_series.json",
               "sweep_scale_scenario2_metrics.json")


def docs_table(results: list[dict]) -> str:
    """The Markdown table docs/studies.md shows, from the files `bench sweep --json` wrote
    (docs/data/sweep_scale_*.json), and the cost of 10,000 variants recomputed from them."""
    from .machine import describe

    lines = [f"Measured {describe(results[0]['machine'])}: `hqpbench bench sweep --variants "
             f"{','.join(str(r['variants']) for r in results[0]['sweeps'])} --steps {results[0]['steps']} "
             "--store LEVEL [--scheduler local] --json`; Scenario 2: `--experiment scenario2 --variants 8 "
             "--steps 3000`.", "",
             "| experiment x steps | store | engine | variants | variants/s | client peak MB | scheduler MB "
             "| folder MB | kB a variant | in flight (limit) | same table as the pool |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for result in results:
        for r in result["sweeps"]:
            sched = f"{r['scheduler_rss_mb']:.0f}" if "scheduler_rss_mb" in r else ""
            same = "" if "same_table_as_pool" not in r else ("yes" if r["same_table_as_pool"] else "no")
            lines.append(f"| {result.get('experiment', 'scenario1_prioritized')} x {result['steps']} | "
                         f"{result['store']} | {result['engine']} | {r['variants']} | {r['variants_per_s']:.3g} | "
                         f"{r['client_peak_rss_mb']:.0f} | {sched} | {r['folder_mb']:.1f} | "
                         f"{r['per_variant_kb']:.1f} | {r['in_flight_peak']} ({r['in_flight_limit']}) | {same} |")
    lines += ["", "10,000 variants, recomputed from the largest sweep of each row above (time on this "
              f"machine's {results[0]['workers']} workers, and on 30 assuming the rate grows with the workers; "
              "disk at the measured size a variant):", "",
              "| experiment x steps | store | engine | hours here | hours on 30 cores | disk GB |",
              "|---|---|---|---|---|---|"]
    for result in results:
        r = result["sweeps"][-1]
        hours = 10_000 / r["variants_per_s"] / 3600
        lines.append(f"| {result.get('experiment', 'scenario1_prioritized')} x {result['steps']} | {result['store']} | "
                     f"{result['engine']} | {hours:.2f} | {hours * result['workers'] / 30:.3f} | "
                     f"{r['per_variant_kb'] * 10_000 / 2**20:.2f} |")
    return "\n".join(lines)
