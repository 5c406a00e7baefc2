"""Time one full kinematics update of the humanoid, as a control step needs it.

One update = set q (PyBullet FK), six frame Jacobians, CoM and CoM Jacobian, and 33 closest-point
pairs with their gradient rows (21 self pairs of the description + 12 robot-bar pairs).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..robot import CollisionWorld, Obstacle, load_robot

FRAMES = ("r_sole", "l_sole", "r_hand", "l_hand", "camera", "waist")
BARS = (
    Obstacle("upper_bar", "capsule", position=(0.45, 0.0, 1.15), rpy=(np.pi / 2, 0, 0), radius=0.02, length=1.2),
    Obstacle("lower_bar", "capsule", position=(0.45, 0.0, 0.85), rpy=(np.pi / 2, 0, 0), radius=0.02, length=1.2),
)
BAR_LINKS = ("HEAD_LINK1_capsule", "CHEST_LINK1_capsule", "RARM_LINK2_capsule", "RARM_LINK3_capsule",
             "RARM_LINK5_capsule", "LARM_LINK5_capsule")


@dataclass(frozen=True)
class KinematicsTiming:
    pairs: int
    total: np.ndarray  # (repeats,) [s]
    parts: dict[str, np.ndarray]


def run_kinematics_benchmark(repeats: int = 2000, seed: int = 0) -> KinematicsTiming:
    model = load_robot("hrp2_standin")
    try:
        world = CollisionWorld(model, BARS)
        pairs = world.compile_pairs(list(model.description.collision_pairs)
                                    + [(link, bar.name) for bar in BARS for link in BAR_LINKS])
        rng = np.random.default_rng(seed)
        q0 = model.half_sitting()
        total = np.empty(repeats)
        parts = {name: np.empty(repeats) for name in ("set q", "6 frame Jacobians", "CoM + Jacobian", "closest points")}
        for i in range(repeats):
            q = q0 + rng.normal(scale=0.02, size=model.nq)
            t0 = time.perf_counter()
            model.update(q, check_limits=False)
            t1 = time.perf_counter()
            for frame in FRAMES:
                model.frame_jacobian(frame)
            t2 = time.perf_counter()
            model.com()
            model.com_jacobian()
            t3 = time.perf_counter()
            world.closest_points(pairs)
            t4 = time.perf_counter()
            total[i] = t4 - t0
            for name, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
                parts[name][i] = dt
        return KinematicsTiming(len(pairs), total, parts)
    finally:
        model.close()


def as_json(timing: KinematicsTiming) -> dict:
    """Medians and 95th percentiles [us], total and per part (what ``--json`` and ``-o`` give)."""
    def stats(values):
        return {"median_us": float(np.median(values) * 1e6), "p95_us": float(np.percentile(values, 95) * 1e6)}

    return {"pairs": timing.pairs, "repeats": len(timing.total), "total": stats(timing.total),
            "parts": {name: stats(values) for name, values in timing.parts.items()}}


DOCS_FILE = "bench_kinematics.json"  # docs/robots.md's paragraph


def docs_table(doc: dict) -> str:
    """docs/robots.md's paragraph from a file ``bench kinematics -o`` wrote."""
    from .machine import describe

    r = doc["result"]
    parts = ", ".join(f"{name} {p['median_us']:.0f} us" for name, p in r["parts"].items())
    return (f"One full update of the humanoid (set q, six frame Jacobians, CoM and its Jacobian, {r['pairs']}\n"
            f"closest-point pairs with gradient rows), {r['repeats']} repeats: median {r['total']['median_us']:.0f} "
            f"us,\n95th percentile {r['total']['p95_us']:.0f} us (target: median <= 500 us). Parts (median): {parts}.\n"
            f"Measured {describe(doc['machine'])}: `{doc['command']}`.")


def format_report(timing: KinematicsTiming) -> str:
    us = 1e6
    lines = [f"kinematics update of hrp2_standin, {len(timing.total)} repeats, {timing.pairs} pairs",
             f"  {'part':<22}{'median [us]':>12}{'p95 [us]':>10}"]
    for name, values in timing.parts.items():
        lines.append(f"  {name:<22}{np.median(values) * us:>12.1f}{np.percentile(values, 95) * us:>10.1f}")
    lines.append(f"  {'total':<22}{np.median(timing.total) * us:>12.1f}{np.percentile(timing.total, 95) * us:>10.1f}"
                 f"   (target: median <= 500 us)")
    return "\n".join(lines)
