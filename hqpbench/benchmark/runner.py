"""Every entrant on every problem of the chosen sets, each entrant in a worker process.

A worker solves one problem at a time and answers with its status, time and point; the
parent waits at most the time limit (plus a second for the answer to travel): a worker that
runs over it is killed and recorded as ``timeout``, one that dies as ``crashed``, and a new
worker takes the next problem. Every row is appended to ``results.jsonl`` as it comes, so a
run that is interrupted or killed is resumed from its folder (``resume``): rows already there
are not run again. A control sequence is solved twice: cold (a new entrant for every step)
and warm (one entrant for the whole sequence, in order).
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import time
from pathlib import Path

from ..jsonl import drop_cut_line, read_records
from .problem import load_problem

log = logging.getLogger(__name__)
GRACE = 1.0  # [s] beyond the time limit for an answer to come back
STARTUP = 120.0  # [s] for a worker to import its entrant


def _worker(conn, name: str, problems: dict) -> None:  # runs in the worker process, forked: it has the problems
    import warnings

    import numpy as np

    from .entrants import registry

    warnings.simplefilter("ignore")
    logging.getLogger("hqpbench").setLevel(logging.CRITICAL)
    factory = registry()[name]
    try:  # the imports an entrant needs happen here, before any problem's clock starts
        factory()
    except Exception:  # noqa: BLE001 - said again, and recorded, on the first problem
        pass
    conn.send("ready")
    warm: dict[str, object] = {}
    while True:
        job = conn.recv()
        if job is None:
            return
        key, sequence, mode = job
        problem = problems[key]
        try:
            if mode == "warm":  # one entrant along the sequence, made at its first step
                if sequence not in warm:
                    warm[sequence] = factory()
                entrant = warm[sequence]
            else:
                entrant = factory()
            t0 = time.perf_counter()
            x = entrant.solve(problem.levels)
            seconds = time.perf_counter() - t0
            x = np.asarray(x, dtype=float).reshape(problem.n)
            status = "solved" if np.all(np.isfinite(x)) else "failed"
            conn.send({"status": status, "seconds": seconds, "x": x.tolist() if status == "solved" else None,
                       "message": "" if status == "solved" else "a non-finite x",
                       "solves": getattr(entrant, "solves", "hqp")})
        except Exception as exc:  # noqa: BLE001 - any failure of an entrant is its result
            conn.send({"status": "failed", "seconds": None, "x": None,
                       "message": f"{type(exc).__name__}: {exc}".splitlines()[0][:300],
                       "solves": getattr(factory, "solves", "hqp")})


class _Worker:
    def __init__(self, name: str, problems: dict):
        ctx = multiprocessing.get_context("fork")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, name, problems), daemon=True)
        self.proc.start()
        child.close()
        self.ready = self.conn.poll(STARTUP) and self._recv() == "ready"

    def _recv(self):
        try:
            return self.conn.recv()
        except EOFError:
            return None

    def ask(self, job, limit: float) -> dict:
        if not self.ready:
            self.close(kill=True)
            return {"status": "crashed", "seconds": None, "x": None,
                    "message": f"the worker did not start within {STARTUP:g} s (exit code {self.proc.exitcode})"}
        try:
            self.conn.send(job)
            answered = self.conn.poll(limit + GRACE)
            if answered:
                return self.conn.recv()
        except (EOFError, BrokenPipeError, OSError):  # the worker died: its end of the pipe closed
            answered = True
        self.close(kill=True)
        if not answered:
            return {"status": "timeout", "seconds": None, "x": None, "message": f"no answer in {limit:g} s"}
        return {"status": "crashed", "seconds": None, "x": None,
                "message": f"the worker died (exit code {self.proc.exitcode})"}

    def close(self, kill: bool = False) -> None:
        if kill:
            self.proc.kill()
        else:
            try:
                self.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        self.proc.join(5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()


def jobs(indexes: list[dict]) -> list[tuple[dict, dict, str]]:
    """(index, entry, mode) in the order they run: every problem cold, then every sequence warm."""
    out = []
    for index in indexes:
        out += [(index, e, "cold") for e in index["problems"]]
        out += [(index, e, "warm") for e in index["problems"] if e.get("sequence")]
    return out


def read_rows(folder: Path) -> list[dict]:
    return read_records(folder / "results.jsonl")


def run(indexes: list[dict], solvers: list[str], folder: Path, time_limit: float, progress=None,
        problems: dict | None = None) -> list[dict]:
    """Solve, append each row to ``folder/results.jsonl``, and return every row (kept and new).
    ``problems``: every problem of the indexes by (set, name), read once here when not given;
    the workers, forked, inherit them."""
    if problems is None:
        problems = {(i["set"], e["name"]): load_problem(i["folder"], e) for i in indexes for e in i["problems"]}
    folder.mkdir(parents=True, exist_ok=True)
    rows = read_rows(folder)
    done = {(r["set"], r["problem"], r["solver"], r["mode"]) for r in rows}
    todo = [(s, j) for s in solvers for j in jobs(indexes)
            if (j[0]["set"], j[1]["name"], s, j[2]) not in done]
    total, count = len(todo), 0
    drop_cut_line(folder / "results.jsonl")
    with open(folder / "results.jsonl", "a") as out:
        for solver in solvers:
            worker = None
            for s, (index, entry, mode) in todo:
                if s != solver:
                    continue
                if worker is None:
                    worker = _Worker(solver, problems)
                answer = worker.ask(((index["set"], entry["name"]), entry.get("sequence"), mode), time_limit)
                if answer["status"] in ("timeout", "crashed"):
                    worker = None
                if answer["seconds"] is not None and answer["seconds"] > time_limit:
                    answer = {**answer, "status": "timeout", "x": None,
                              "message": f"{answer['seconds']:.3g} s, over the {time_limit:g} s limit"}
                row = {"set": index["set"], "problem": entry["name"], "solver": solver, "mode": mode, **answer}
                out.write(json.dumps(row) + "\n")
                out.flush()
                rows.append(row)
                count += 1
                if progress is not None:
                    progress(count, total, row)
            if worker is not None:
                worker.close()
    return rows
