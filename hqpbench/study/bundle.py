"""Self-contained cluster tasks: the files a variant needs travel with it.

A Dask worker may run on a machine that has hqpbench installed and nothing else: not the
experiment file, not the robot description, URDF and meshes, not the DBC or EDS file. The
client packs those files once per study (a tar of the files relative to their common folder,
made byte for byte the same from the same files), names the pack by its SHA-256, and scatters
it to the cluster once; each worker unpacks it once into its cache
(``$XDG_CACHE_HOME/hqpbench/bundles/DIGEST``, else ``~/.cache/...``) and runs the variant
from there. Not packed: robots shipped with hqpbench and named by name, and files inside
``pybullet_data`` (every worker has both).

Paths a file names relative to itself keep working, since the layout is kept. An absolute path
(``robot: /home/me/r.yaml``, or in ``set:``) is rewritten to its copy in the cache.
"""

from __future__ import annotations

import hashlib
import io
import logging
import os
import tarfile
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

from ..experiment.files import PATH_KEYS

log = logging.getLogger(__name__)
MAX_BYTES = 2 * 2**30  # a pack larger than this is refused (a mistake, not a robot)


@dataclass(frozen=True)
class Bundle:
    digest: str  # SHA-256 of ``data``
    root: str  # the client's folder the files are relative to
    files: tuple[str, ...]  # relative paths
    data: bytes  # an uncompressed tar
    rewrites: tuple[tuple[str, str], ...] = ()  # (key, path relative to root): absolute paths in the file


def make_bundle(experiment: str, overrides=(), more=()) -> Bundle:
    """The pack of every file the experiment (and ``more`` override sets, e.g. each listed value
    of a parameter that names a file) needs, relative to their common folder."""
    from ..experiment.files import files_of

    files, absolute = files_of(experiment, overrides)
    for extra in more:
        more_files, more_absolute = files_of(experiment, extra)
        files += more_files
        absolute += more_absolute
    unique = sorted(set(files))
    root = Path(os.path.commonpath([str(f.parent) for f in unique]))
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w", format=tarfile.PAX_FORMAT) as tar:
        for f in unique:  # the same files give the same bytes: no times, owners or modes
            data = f.read_bytes()
            info = tarfile.TarInfo(str(f.relative_to(root)))
            info.size, info.mtime, info.mode = len(data), 0, 0o644
            tar.addfile(info, io.BytesIO(data))
    data = buf.getvalue()
    if len(data) > MAX_BYTES:
        from .engine import StudyEngineError

        raise StudyEngineError(f"the files of {experiment} make {len(data) / 2**30:.1f} GiB (at most "
                               f"{MAX_BYTES / 2**30:.0f} GiB are sent to workers)")
    rewrites = tuple(sorted({(k, str(p.resolve().relative_to(root))) for k, p in absolute}))
    bundle = Bundle(hashlib.sha256(data).hexdigest(), str(root), tuple(str(f.relative_to(root)) for f in unique),
                    data, rewrites)
    log.info("bundle %s: %d files, %d bytes, under %s", bundle.digest[:12], len(unique), len(data), root)
    return bundle


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "hqpbench" / "bundles"


def materialize(digest: str, data: bytes) -> Path:
    """The pack unpacked in this machine's cache (once: a folder named by the digest is whole,
    since it is renamed into place only when complete)."""
    target = cache_dir() / digest
    if target.is_dir():
        return target
    if hashlib.sha256(data).hexdigest() != digest:
        raise ValueError(f"bundle {digest[:12]}: the bytes received do not match their digest")
    target.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{digest[:12]}-", dir=target.parent))
    with tarfile.open(fileobj=io.BytesIO(data), mode="r") as tar:
        tar.extractall(scratch, filter="data")
    try:
        scratch.rename(target)
    except OSError:  # another worker of this machine was first: the same bytes
        import shutil

        shutil.rmtree(scratch, ignore_errors=True)
    return target


def localize(task, bundle_root: str, rewrites, here: Path):
    """``task`` with its files in ``here`` (the unpacked bundle) instead of under ``bundle_root``."""
    root = Path(bundle_root)

    def moved(value):
        if isinstance(value, str) and Path(value).is_absolute() and Path(value).is_relative_to(root):
            return str(here / Path(value).relative_to(root))
        return value

    first = tuple((k, str(here / rel)) for k, rel in rewrites)  # the file's own absolute paths
    overrides = tuple((k, moved(v) if k in PATH_KEYS else v) for k, v in task.overrides)
    return replace(task, experiment=moved(task.experiment), overrides=(*first, *overrides))
