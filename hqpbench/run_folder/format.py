"""The run folder format, version 3: the one contract between the control loop and its readers.

Layout::

    RUN/
      manifest.json   format_version (3), hqpbench and package versions, git commit and dirty
                      flag, source digest, platform, command, pid and host of the writer,
                      started / ended, status, error, dt, steps planned and completed, the task
                      table, the joint names, actuated_joints (names, first q column, limits),
                      ``series`` (the index of the streams below) and, once the run has ended,
                      ``files``: the size and SHA-256 of every data file
      config.yaml     the resolved experiment (after --set overrides)
      overrides.yaml  the --set overrides, in order
      scene.json      what readers draw without the robot: every collision shape (link, type,
                      dimensions, mesh file), the obstacles, the targets, the gaze and the
                      vision field, the frames whose poses are recorded
      heartbeat       touched at every flush while the run is going; removed when it ends
      series/*.bin    the streams, appended while the run goes (below)
      q.csv qdot.csv tasks.csv margins.csv levels.csv timing.csv
                      the same numbers as CSV, for people and spreadsheets (shortest exact text),
                      written when the run ends
      summary.json    final and worst residuals, worst margins, timing medians, status, and
                      per gaze task the angle to its target [deg] (initial, final, min)

Streams: raw little-endian rows, C order, no header (the index in the manifest names the dtype
and the columns), appended and flushed at least every ``FLUSH_SECONDS`` of wall time and every
``FLUSH_STEPS`` steps, so a killed writer loses at most the last second. ``np.fromfile(path,
dtype).reshape(-1, len(columns))`` reads one; a partial last row (the writer died mid-write)
is dropped by the reader. State streams have one row per configuration q_0 .. q_N (N + 1
rows once the run completed), step streams one row per solved step 0 .. N-1:

| stream  | rows  | dtype   | columns                                                            |
|---------|-------|---------|--------------------------------------------------------------------|
| q       | state | float64 | q per joint, free-flyer first [m or rad]                           |
| tasks   | state | float64 | residual of every task: ||f|| or ||max(0, g)|| (task units)        |
| margins | state | float64 | every inequality task's margin -max(g) (> 0: room left; nan: the   |
|         |       |         | task does not apply, e.g. a vision field beyond its ends)          |
| shapes  | state | float32 | world pose of every collision shape of scene.json: x y z [m] and   |
|         |       |         | the quaternion qx qy qz qw, 7 columns a shape                      |
| frames  | state | float32 | world pose of every frame of scene.json, 7 columns a frame         |
| pairs   | state | float32 | every collision pair (``task:A|B``): distance d [m] and the        |
|         |       |         | closest points ax ay az on A, bx by bz on B, 7 columns a pair      |
|         |       |         | (absent when no collision task; scene.json lists the pairs)        |
| qdot    | step  | float64 | qdot per joint [m/s or rad/s]                                      |
| levels  | step  | float64 | value:<level> (optimal value), saturated:<level> (inequality rows  |
|         |       |         | active: C qdot - d >= -1e-7 max(1, |d|), hqp.VIOLATION_TOL, as the |
|         |       |         | solver's reports), saturated:total, worst_margin:<level>           |
|         |       |         | (min of d - C qdot over the level's inequality rows; nan if none), |
|         |       |         | fallback:<level> (1 when a fallback solver answered the level),    |
|         |       |         | no_interior:<level> (1 when the level was solved in a set without  |
|         |       |         | interior: its value moves with round-off; docs/cascade.md)         |
| timing  | step  | float64 | kinematics, build, solve (with the check for sets without          |
|         |       |         | interior), residuals (every task's residual, with the step's       |
|         |       |         | closest-point query), record (margins, poses, appending to the     |
|         |       |         | streams), total [s] (not deterministic)                            |
| commanded | step | float64 | closed-loop runs only: q_k+1 the controller commanded, per        |
|         |       |         | actuated joint [rad or m] (the free-flyer is the controller's own) |
| measured | step | float64 | closed-loop runs only: q_k+1 as the joints answered it (nan at the |
|         |       |         | cycle where the loop stopped); the next step starts from it        |

The CSV files add the time ``t = k dt`` [s] as their first column (timing.csv: ``step``).

A run that failed because a level could not be solved (or the velocity was not finite) also
holds ``failed_step.json``: the levels of the step that failed, in the stack file format of
``hqpbench solve`` (``hqpbench solve RUN/failed_step.json`` replays it; ``hqpbench benchmark
--record RUN`` scores it), with the step and the error in its ``description``.

Why raw binary streams: appending a 250-value row as text ('%.17g' or repr) took 126-163 us a
step on the development machine, about 10 % of a Scenario-1 step with the direct backend;
appending the same row as bytes took 2.8 us. The CSV files are derived once at the end.

Status: ``running`` while the writer lives; ``completed``, ``failed`` (solver failure,
non-finite velocity, full disk, bus error) or ``interrupted`` (SIGINT, SIGTERM, SIGHUP) once
it ended. A reader reports a ``running`` folder whose writer is gone (same host and its pid no
longer alive, or the heartbeat older than ``STALE_SECONDS``) as ``crashed``, and still reads
every complete step.

Everything but timing and manifest.json is byte-identical for the same experiment file and
hqpbench version. Version 3 adds the closed-loop streams and the manifest's ``hil`` (and, later,
the levels' ``no_interior:`` columns: a reader finds a stream's columns in the manifest); a version 2
folder is a version 3 folder without them and is read as such. Format 1 (CSV files and
series.npz, no streams) is still read.
"""

from __future__ import annotations

from dataclasses import dataclass

from .records import TIMING_COLUMNS, LevelRows

FORMAT_VERSION = 3
READABLE_VERSIONS = (1, 2, 3)
FLUSH_SECONDS = 0.5  # [s] at most this much wall time between flushes while steps are computed
FLUSH_STEPS = 256  # and at most this many steps
STALE_SECONDS = 120.0  # [s] a running folder whose heartbeat is older than this is crashed
# pruned: a tuning stopped the trial early (its intermediate values could not win); the folder
# holds the steps up to there and says where in its error
STATUSES = ("running", "completed", "failed", "interrupted", "pruned")
ENDED = ("completed", "failed", "interrupted", "pruned")
POSE_COLUMNS = ("x", "y", "z", "qx", "qy", "qz", "qw")
PAIR_COLUMNS = ("d", "ax", "ay", "az", "bx", "by", "bz")
MAX_MANIFEST_BYTES = 16 * 2**20  # a manifest is a few kB; anything larger is not one
CSV_EXPORTS = ("q", "qdot", "tasks", "margins", "levels", "timing")
FAILED_STEP = "failed_step.json"  # a failed run's unsolved step, as a stack file (hqpbench solve)


@dataclass(frozen=True)
class StreamSpec:
    """One stream of the index: name, numpy dtype string, column names, "state" or "step" rows.

    A stream of structured rows (the recorded stacks) has no column names but a ``layout``
    saying how a row is cut, and its width there.
    """

    name: str
    dtype: str
    columns: tuple[str, ...]
    rows: str
    layout: dict | None = None

    @property
    def file(self) -> str:
        return f"series/{self.name}.bin"

    @property
    def width(self) -> int:
        return int(self.layout["width"]) if self.layout is not None else len(self.columns)

    def as_dict(self) -> dict:
        out = {"file": self.file, "dtype": self.dtype, "columns": list(self.columns), "rows": self.rows}
        if self.layout is not None:
            out["layout"] = self.layout
        return out


def stacks_spec(n: int, levels) -> StreamSpec:
    """The ``stacks`` stream of ``run --record-stacks``: per step, every level's A, b, C, d
    (row-major) one after the other; ``levels`` gives (name, rho, m_eq, m_in) each."""
    entries = [{"name": name, "rho": float(rho), "m_eq": int(m_eq), "m_in": int(m_in)}
               for name, rho, m_eq, m_in in levels]
    width = sum((e["m_eq"] + e["m_in"]) * (n + 1) for e in entries)
    return StreamSpec("stacks", "<f8", (), "step", {"n": int(n), "levels": entries, "width": width})


def pose_columns(names) -> tuple[str, ...]:
    return tuple(f"{name}:{c}" for name in names for c in POSE_COLUMNS)


def pair_columns(names) -> tuple[str, ...]:
    return tuple(f"{name}:{c}" for name in names for c in PAIR_COLUMNS)


def stream_specs(joints, tasks, inequality_tasks, levels, shapes, frames, pairs=(),
                 tracked=()) -> dict[str, StreamSpec]:
    """The streams of a run with these joints, tasks, levels, shapes, frames and collision pairs;
    ``tracked``: the actuated joints of a closed-loop run (commanded and measured q_k+1)."""
    specs = [
        StreamSpec("q", "<f8", tuple(joints), "state"),
        StreamSpec("tasks", "<f8", tuple(tasks), "state"),
        StreamSpec("margins", "<f8", tuple(inequality_tasks), "state"),
        StreamSpec("shapes", "<f4", pose_columns(shapes), "state"),
        StreamSpec("frames", "<f4", pose_columns(frames), "state"),
        *([StreamSpec("pairs", "<f4", pair_columns(pairs), "state")] if pairs else []),
        StreamSpec("qdot", "<f8", tuple(joints), "step"),
        StreamSpec("levels", "<f8", LevelRows.columns(levels), "step"),
        StreamSpec("timing", "<f8", TIMING_COLUMNS, "step"),
        *([StreamSpec("commanded", "<f8", tuple(tracked), "step"),
           StreamSpec("measured", "<f8", tuple(tracked), "step")] if tracked else []),
    ]
    return {spec.name: spec for spec in specs}
