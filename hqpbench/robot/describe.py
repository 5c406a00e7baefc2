"""A starter robot description for a URDF: what ``hqpbench describe`` writes.

The self-collision pairs follow the rule of MoveIt's setup assistant for its SRDF: every pair
of links with collision geometry, minus the pairs joined by a joint (their shapes touch by
construction; links without geometry in between do not count), the pairs closer than
``d_min`` in the reference configuration (a collision constraint would refuse to start) or in
contact in every sample, and the pairs that never come closer than
``d_min`` over a seeded sample of configurations within the joint limits (they cannot collide).
"""

from __future__ import annotations

import datetime
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import InputFileError
from .collision import CollisionWorld
from .description import PYBULLET_DATA, data_path
from .model import RobotModel

log = logging.getLogger(__name__)

UNBOUNDED_RANGE = np.pi  # continuous and spherical angles are sampled in [-pi, pi]


@dataclass(frozen=True)
class PairReport:
    """One candidate pair, kept or not, and why."""

    a: str
    b: str
    closest: float  # [m] smallest distance over the samples (negative: penetrating)
    reason: str  # "kept", "adjacent", "near at the reference", "always in contact", "never near"


def _geometry_parent(model: RobotModel, world: CollisionWorld, row: int) -> int:
    """The nearest ancestor row with geometry (-1 if none)."""
    row = model.parent_row[row]
    while row >= 0 and not world.has_geometry(model.link_names[row]):
        row = model.parent_row[row]
    return row


def sample_configurations(model: RobotModel, count: int, seed: int) -> np.ndarray:
    """``count`` configurations uniform within the joint limits (unbounded joints in [-pi, pi];
    the free-flyer at the origin: it does not change self-distances)."""
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(model.lower), model.lower, -UNBOUNDED_RANGE)
    upper = np.where(np.isfinite(model.upper), model.upper, UNBOUNDED_RANGE)
    q = rng.uniform(lower, upper, size=(count, model.nq))
    q[:, :model.n_virtual] = 0.0
    return q


def self_collision_pairs(model: RobotModel, samples: int = 1000, d_min: float = 0.01,
                         seed: int = 0) -> list[PairReport]:
    """Every candidate pair of links with geometry, with its fate (see the module docstring)."""
    world = CollisionWorld(model)
    try:
        rows = [r for r, name in enumerate(model.link_names) if world.has_geometry(name)]
        adjacent = {frozenset((r, _geometry_parent(model, world, r))) for r in rows}
        candidates = [(a, b) for i, a in enumerate(rows) for b in rows[i + 1:]]
        names = [(model.link_names[a], model.link_names[b]) for a, b in candidates]
        free = [k for k, (a, b) in enumerate(candidates) if frozenset((a, b)) not in adjacent]
        compiled = world.compile_pairs([names[k] for k in free])
        start = model.q
        reference = model.half_sitting()
        model.update(reference, check_limits=False)
        at_reference = world.distances(compiled)
        closest = at_reference.copy()
        always = at_reference < 0
        for q in sample_configurations(model, samples, seed):
            model.update(q, check_limits=False)
            d = world.distances(compiled)
            np.minimum(closest, d, out=closest)
            always &= d < 0
        model.update(start, check_limits=False)
    finally:
        world.close()
    reports, where = [], {k: i for i, k in enumerate(free)}
    for k, (a, b) in enumerate(names):
        if k not in where:
            reports.append(PairReport(a, b, float("nan"), "adjacent"))
            continue
        i = where[k]
        if at_reference[i] < d_min:
            reason = "near at the reference"
        elif always[i]:
            reason = "always in contact"
        elif closest[i] > d_min:
            reason = "never near"
        else:
            reason = "kept"
        reports.append(PairReport(a, b, float(closest[i]), reason))
    return reports


def _flow(name: str) -> str:
    """A YAML scalar for a link name (quoted when YAML would read it as something else)."""
    import yaml

    return name if yaml.safe_load(name) == name and ":" not in name and "#" not in name else repr(name)


def describe(urdf: str | Path, floating: bool = False, out: str | Path | None = None, samples: int = 1000,
             d_min: float = 0.01, seed: int = 0) -> tuple[str, list[PairReport]]:
    """The description text (YAML with comments) and the pair reports. ``out`` is where the
    text will be written (the URDF path is made relative to it; default: the working folder)."""
    given = str(urdf)
    urdf = data_path(given)
    if not urdf.is_file():
        raise InputFileError(given, "urdf", "no such file")
    base_dir = Path(out).resolve().parent if out is not None else Path.cwd()
    # a pybullet_data file keeps the portable form; any other is relative to the output
    urdf_key = given if given.startswith(PYBULLET_DATA) else os.path.relpath(urdf.resolve(), base_dir)
    with RobotModel.from_file(urdf, floating=floating) as model:
        reports = self_collision_pairs(model, samples=samples, d_min=d_min, seed=seed)
        links = [n for n in model.link_names if n in {link.get("name") for link in _links(urdf)}]
        nq, dof = model.nq, model.nq - model.n_virtual
    kept = [r for r in reports if r.reason == "kept"]
    counts = {}
    for r in reports:
        counts[r.reason] = counts.get(r.reason, 0) + 1
    today = datetime.date.today().isoformat()
    lines = [
        f"# Starter description of {urdf.name}, written by `hqpbench describe` on {today}.",
        "# Each key is documented in docs/robots.md of hqpbench. Check the collision pairs, then",
        "# name the soles and the camera if your tasks need them.",
        f"name: {_flow(urdf.stem)}",
        f"urdf: {_flow(urdf_key)}",
        f"base: {'floating' if floating else 'fixed'}"
        + ("   # six virtual joints base_tx..base_rx added at load" if floating else ""),
        f"# {dof} joint coordinates" + (" + 6 of the free-flyer" if floating else "") + f" = {nq} columns of q",
        "",
        "# One frame per link: the link's URDF frame (its joint frame, not its centre of mass).",
        "# Add points on links with xyz (and rpy, URDF roll-pitch-yaw) in that frame.",
        "frames:",
        *[f"  {_flow(n)}: {{link: {_flow(n)}}}" for n in links],
        "",
        "# Support polygons for com tasks: vertices (x, y) [m] in a frame under each foot, e.g.",
        "# a frame  r_sole: {link: right_foot, xyz: [0, 0, -0.05]}  and",
        "# soles:",
        "#   r_sole: [[0.10, 0.05], [-0.08, 0.05], [-0.08, -0.05], [0.10, -0.05]]",
        "",
        "# The gaze point and optical axis (in the camera frame) for gaze and vision-field tasks:",
        "# camera: {frame: head, axis: [1, 0, 0]}",
        "",
        f"# Self-collision pairs: {len(reports)} pairs of links with geometry, of which "
        + ", ".join(f"{v} {k}" for k, v in sorted(counts.items()) if k != "kept") + ";",
        f"# kept: the {len(kept)} that come within {d_min} m over {samples} configurations sampled within the",
        f"# limits (seed {seed}). The comment gives the closest distance seen [m].",
    ]
    if kept:
        lines.append("collision_pairs:")
        lines += [f"  - [{_flow(r.a)}, {_flow(r.b)}]   # {r.closest:.3f}" for r in kept]
    else:
        lines.append("collision_pairs: []")
    lines += ["", "# The reference configuration: joints not named are 0 (clipped into the limits).",
              "half_sitting: {}", ""]
    return "\n".join(lines), reports


def _links(urdf: Path):
    from .urdf import links, parse

    return links(parse(urdf))
