"""A run folder read back through its documented format only (hqpbench/run_folder.py)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..exceptions import RunFolderError
from ..run_folder import read_csv

REQUIRED = ("manifest.json", "config.yaml", "q.csv", "tasks.csv", "levels.csv", "timing.csv")


@dataclass(frozen=True)
class Series:
    header: list[str]
    data: np.ndarray

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.header.index(name)]
        except ValueError:
            raise RunFolderError(f"no column {name!r}; columns: {', '.join(self.header)}") from None


@dataclass(frozen=True)
class RunData:
    path: Path
    manifest: dict
    config: dict
    q: Series
    tasks: Series
    levels: Series
    timing: Series

    @property
    def name(self) -> str:
        return self.manifest.get("name", self.path.name)

    @classmethod
    def load(cls, path: str | Path) -> RunData:
        path = Path(path)
        if not path.is_dir():
            raise RunFolderError(f"{path}: no such run folder; `hqpbench run EXPERIMENT.yaml` makes one")
        for name in REQUIRED:
            if not (path / name).is_file():
                raise RunFolderError(f"{path}: missing {name}; the folder is incomplete. Rerun the experiment "
                                     f"with `hqpbench run EXPERIMENT.yaml` to make a complete run folder")
        manifest = json.loads((path / "manifest.json").read_text())
        if manifest.get("format_version") != 1:
            raise RunFolderError(f"{path}: run folder format {manifest.get('format_version')!r}; "
                                 "this hqpbench reads format 1")
        if manifest.get("status") == "running":
            raise RunFolderError(f"{path}: the run is still running or was killed before it wrote its series "
                                 "(manifest status 'running')")
        config = yaml.safe_load((path / "config.yaml").read_text())
        return cls(path, manifest, config, *(Series(*read_csv(path / f"{n}.csv"))
                                             for n in ("q", "tasks", "levels", "timing")))
