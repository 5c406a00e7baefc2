"""Users' robots: every pybullet_data URDF with six movable joints or more, each with the stack a
new user writes first (tests/test_users_corpus.py runs them all; the HQP benchmark has no
``users`` set of them yet: most of their hard steps cannot be certified at its 1e-12).

The stack, generated from the robot alone (``write_experiment``):

- constraints: ``joint_limits`` (gain 0.5, margin 0.02, the speed bounds) and ``collision``
  with the self-collision pairs ``hqpbench describe`` keeps and a sphere beside the reach path,
  paired with the reaching frame's link;
- a ``position`` level: the frame moved by the most joints (the end of the longest chain) to
  a target at 70 % of its sampled reach from the base, 40 degrees around the vertical from
  where it starts (45 degrees off the vertical for a chain that starts straight up);
- an ``orientation`` level holding the orientation of the chain's middle link;
- a ``posture`` level to the neutral posture;
- every level at ``rho`` (the schema's default is 0).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

#: every URDF of pybullet_data that loads with 6 movable joints or more (``discover`` lists them;
#: tests/test_users_corpus.py checks that this list is that one)
URDFS = (
    "a1/a1.urdf", "aliengo/aliengo.urdf", "biped/biped2d_pybullet.urdf", "franka_panda/panda.urdf",
    "humanoid/humanoid.urdf", "kuka_iiwa/model.urdf", "kuka_iiwa/model_free_base.urdf",
    "kuka_iiwa/model_vr_limits.urdf", "laikago/laikago.urdf", "laikago/laikago_toes.urdf",
    "laikago/laikago_toes_limits.urdf", "laikago/laikago_toes_zup.urdf", "laikago/laikago_toes_zup_lores.urdf",
    "mini_cheetah/mini_cheetah.urdf", "quadruped/microtaur/microtaur.urdf", "quadruped/minitaur.urdf",
    "quadruped/minitaur_derpy.urdf", "quadruped/minitaur_fixed_knees.urdf", "quadruped/minitaur_rainbow_dash.urdf",
    "quadruped/minitaur_rainbow_dash_v1.urdf", "quadruped/minitaur_v1.urdf", "quadruped/quadruped.urdf",
    "quadruped/spirit40.urdf", "quadruped/spirit40newer.urdf", "quadruped/vision60.urdf", "r2d2.urdf",
    "racecar/racecar.urdf", "racecar/racecar_differential.urdf", "xarm/xarm6_robot.urdf",
    "xarm/xarm6_robot_white.urdf", "xarm/xarm6_with_gripper.urdf",
)
MIN_JOINTS = 6
SAMPLES = 200  # configurations: describe's pair search and the reach estimate
REACH_FRACTION, TURN = 0.7, math.radians(40.0)


def discover() -> list[str]:
    """The URDFs of the installed pybullet_data that PyBullet loads with MIN_JOINTS movable
    joints (revolute, prismatic, spherical) or more."""
    import pybullet
    import pybullet_data

    from .._c_output import c_output_silenced

    root = Path(pybullet_data.getDataPath())
    found = []
    client = pybullet.connect(pybullet.DIRECT)
    try:
        for path in sorted(root.rglob("*.urdf")):
            try:
                with c_output_silenced((1, 2)):
                    body = pybullet.loadURDF(str(path), physicsClientId=client)
            except pybullet.error:
                continue
            kinds = [pybullet.getJointInfo(body, j, physicsClientId=client)[2]
                     for j in range(pybullet.getNumJoints(body, physicsClientId=client))]
            if sum(k in (pybullet.JOINT_REVOLUTE, pybullet.JOINT_PRISMATIC, pybullet.JOINT_SPHERICAL)
                   for k in kinds) >= MIN_JOINTS:
                found.append(path.relative_to(root).as_posix())
            pybullet.removeBody(body, physicsClientId=client)
    finally:
        pybullet.disconnect(client)
    return found


def _slug(urdf: str) -> str:
    return urdf.removesuffix(".urdf").replace("/", "_")


def _layout(model, links_with_shapes: set[str]) -> dict:
    """The reaching frame, the held frame, the target and the obstacle, from the robot alone."""
    from ..robot.describe import sample_configurations

    q0 = model.neutral()
    model.update(q0, check_limits=False)
    names = [n for n in model.frame_names if n in links_with_shapes] or list(model.frame_names)
    # the frame moved by the most joints: the end of the longest chain (ties: the farthest out)
    moved = {n: int(np.count_nonzero(np.abs(model.frame_jacobian(n)).sum(axis=0) > 1e-9)) for n in names}
    start = {n: model.frame_position(n).copy() for n in names}
    frame = max(names, key=lambda n: (moved[n], float(np.linalg.norm(start[n]))))
    chain = sorted((n for n in names if moved[n] and n != frame and set(
        np.flatnonzero(np.abs(model.frame_jacobian(n)).sum(axis=0) > 1e-9)) <= set(
        np.flatnonzero(np.abs(model.frame_jacobian(frame)).sum(axis=0) > 1e-9))), key=lambda n: moved[n])
    held = chain[len(chain) // 2] if chain else frame
    base = np.zeros(3) if model.n_virtual else model.link_pose(model.link_names[0])[0].copy()
    reach = 0.0
    for q in sample_configurations(model, SAMPLES, seed=0):
        model.update(q, check_limits=False)
        reach = max(reach, float(np.linalg.norm(model.frame_position(frame) - base)))
    model.update(q0, check_limits=False)
    out = start[frame] - base
    c, s = math.cos(TURN), math.sin(TURN)
    turned = np.array([c * out[0] - s * out[1], s * out[0] + c * out[1], out[2]])
    if math.hypot(turned[0], turned[1]) < 0.3 * np.linalg.norm(turned):
        # a chain standing straight up (the KUKA at 0) would aim along its own axis, a singular
        # direction: tilt the target 45 degrees towards x instead
        c45 = math.cos(math.pi / 4)
        turned = np.array([c45 * np.linalg.norm(turned), 0.0, c45 * turned[2]]) if turned[2] else np.array([1.0, 0, 0])
    target = base + REACH_FRACTION * max(reach, 1e-3) * turned / np.linalg.norm(turned)
    # the sphere beside the path, at its middle, out of the way by its radius and a margin
    radius = max(0.02, 0.08 * reach)
    middle = 0.5 * (start[frame] + target)
    path = target - start[frame]
    side = np.cross(path, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-9:
        side = np.cross(path, [1.0, 0.0, 0.0])
    side = side / max(np.linalg.norm(side), 1e-12)
    return {"frame": frame, "held": held, "target": target, "reach": reach,
            "sphere": (middle + (radius + 0.1 * reach) * side, radius)}


def write_experiment(urdf: str, folder: str | Path, rho: float = 0.0, steps: int = 200,
                     backend: str = "direct") -> Path:
    """The description (``describe``) and the experiment of ``urdf`` (pybullet_data relative)
    in ``folder``; returns the experiment's path."""
    from ..robot.describe import describe
    from ..robot.model import RobotModel

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    slug = _slug(urdf)
    description = folder / f"{slug}_robot.yaml"
    if not description.is_file():  # one description for every rho and backend
        text, _ = describe(f"pybullet_data:{urdf}", out=description, samples=SAMPLES)
        description.write_text(text)
    with RobotModel.from_file(description) as model:
        layout = _layout(model, {shape.link for shape in model.collision_shapes})
    center, radius = layout["sphere"]
    doc = {
        "name": f"users_{slug}", "robot": description.name, "initial_posture": "neutral", "dt": 0.01,
        "steps": steps, "solver": {"backend": backend},
        "obstacles": [{"name": "ball", "shape": "sphere", "position": [round(float(v), 6) for v in center],
                       "radius": round(float(radius), 6)}],
        "constraints": [{"type": "joint_limits", "gain": 0.5, "margin": 0.02},
                        {"type": "collision", "gain": 0.5, "d_min": 0.01, "self_pairs": True,
                         "obstacle_links": [layout["frame"]]}],
        "levels": [{"name": "reach", "rho": rho, "tasks": [
                        {"type": "position", "frame": layout["frame"], "gain": 1.0,
                         "target": [round(float(v), 6) for v in layout["target"]]}]},
                   {"name": "orientation", "rho": rho, "tasks": [
                       {"type": "orientation", "frame": layout["held"], "gain": 1.0}]},
                   {"name": "posture", "rho": rho, "tasks": [
                       {"type": "posture", "gain": 0.5, "reference": "neutral"}]}],
    }
    path = folder / f"{slug}_rho{rho:g}_{backend}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


__all__ = ["URDFS", "discover", "write_experiment"]
