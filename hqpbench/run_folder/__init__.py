"""The run folder: a documented, versioned, self-describing format (``format.py`` says it all).

This package is the contract itself and imports nothing of hqpbench but its exceptions: the
control loop writes with ``RunWriter``; plots, CAN replay, paper, benchmarks and users' scripts
read with ``RunFolder``, without importing the loop.
"""

from .format import FORMAT_VERSION, StreamSpec, stacks_spec, stream_specs
from .listing import RunEntry, expand_studies, list_runs, study_kind, variant_runs
from .reader import RunFolder, Series, read_csv
from .records import ActuatedJoints, LevelRows, Manifest, RunFacts, Scene, TaskRecord, TimingRow
from .summary import summarize
from .writer import (
    DiskFullError,
    RunWriter,
    csv_bytes,
    export_csv,
    keep_metrics_only,
    new_run_dir,
    now,
    replace_file,
    write_json,
    write_yaml,
)

__all__ = [
    "FORMAT_VERSION",
    "ActuatedJoints",
    "LevelRows",
    "Manifest",
    "RunFacts",
    "Scene",
    "TaskRecord",
    "TimingRow",
    "DiskFullError",
    "RunEntry",
    "RunFolder",
    "RunWriter",
    "export_csv",
    "keep_metrics_only",
    "Series",
    "StreamSpec",
    "csv_bytes",
    "list_runs",
    "expand_studies",
    "study_kind",
    "variant_runs",
    "new_run_dir",
    "now",
    "read_csv",
    "stacks_spec",
    "stream_specs",
    "summarize",
    "replace_file",
    "write_json",
    "write_yaml",
]
