"""Write hrp2_standin.urdf: the HRP-2-class kinematic stand-in (not HRP-2).

Every dimension that is not public is a named constant below; README.md beside this file gives
the reason for each. Run ``python robots/hrp2_standin/make_urdf.py`` after changing one; the
tests check that the committed URDF is this script's output.

Conventions that the kinematic layer relies on (see hqpbench/robot):
- each joint's child link frame sits on the joint axis, axes along x, y or z of that frame;
- inertial frames have rpy = 0 (PyBullet measures ``localPosition`` in those axes);
- each collision capsule lives alone on its own fixed child link with an identity collision
  origin, so that no link has a compound shape (PyBullet's swapped-points pitfall).
"""

from __future__ import annotations

import math
from pathlib import Path

# --- published (sot-torque-control, sot-hrp2; LAAS-CNRS) ---------------------------------
THIGH = 0.30
SHANK = 0.30
ANKLE_TO_SOLE = 0.105
# --- estimates (see README.md) -----------------------------------------------------------
HIP_Y = 0.06  # hip spacing from the waist centre
CHEST_Z = 0.10  # waist origin (hip height) to the chest joints
SHOULDER_Y, SHOULDER_Z = 0.25, 0.35  # chest joints to shoulder joints
NECK_Z = 0.394  # chest joints to neck joints
UPPER_ARM, FOREARM = 0.25, 0.25
HAND_CENTRE = 0.12  # wrist joints to the hand centre (force sensor at 0.087)

X, Y, Z = "1 0 0", "0 1 0", "0 0 1"

# name: (mass kg, CoM offset in the link frame, box-equivalent radius, length) for the inertia
MASSES = {
    "BODY": (8.0, (0.0, 0.0, 0.05), 0.13, 0.20),
    "CHEST_LINK0": (0.5, (0.0, 0.0, 0.0), 0.05, 0.05),
    "CHEST_LINK1": (15.0, (-0.02, 0.0, 0.22), 0.15, 0.40),
    "HEAD_LINK0": (0.3, (0.0, 0.0, 0.0), 0.04, 0.04),
    "HEAD_LINK1": (4.0, (0.02, 0.0, 0.15), 0.12, 0.20),
    "LEG_LINK0": (0.5, (0.0, 0.0, 0.0), 0.05, 0.05),
    "LEG_LINK1": (0.5, (0.0, 0.0, 0.0), 0.05, 0.05),
    "LEG_LINK2": (4.5, (0.0, 0.0, -THIGH / 2), 0.07, THIGH),
    "LEG_LINK3": (3.0, (0.0, 0.0, -SHANK / 2), 0.06, SHANK),
    "LEG_LINK4": (0.3, (0.0, 0.0, 0.0), 0.04, 0.04),
    "LEG_LINK5": (1.5, (0.015, 0.0, -0.08), 0.05, 0.23),
    "ARM_LINK0": (0.4, (0.0, 0.0, 0.0), 0.05, 0.05),
    "ARM_LINK1": (0.4, (0.0, 0.0, 0.0), 0.05, 0.05),
    "ARM_LINK2": (2.0, (0.0, 0.0, -UPPER_ARM / 2), 0.055, UPPER_ARM),
    "ARM_LINK3": (1.2, (0.0, 0.0, -FOREARM / 2), 0.05, FOREARM),
    "ARM_LINK4": (0.2, (0.0, 0.0, 0.0), 0.04, 0.04),
    "ARM_LINK5": (0.6, (0.0, 0.0, -0.08), 0.045, 0.12),
}

# joint limits (rad), public HRP-2 order; the grippers are dropped
LIMITS = {
    "RLEG_JOINT0": (-0.785398, 0.523599), "RLEG_JOINT1": (-0.610865, 0.349066),
    "RLEG_JOINT2": (-2.18166, 0.733038), "RLEG_JOINT3": (-0.0349066, 2.61799),
    "RLEG_JOINT4": (-1.309, 0.733038), "RLEG_JOINT5": (-0.349066, 0.610865),
    "LLEG_JOINT0": (-0.523599, 0.785398), "LLEG_JOINT1": (-0.349066, 0.610865),
    "LLEG_JOINT2": (-2.18166, 0.733038), "LLEG_JOINT3": (-0.0349066, 2.61799),
    "LLEG_JOINT4": (-1.309, 0.733038), "LLEG_JOINT5": (-0.610865, 0.349066),
    "CHEST_JOINT0": (-0.785398, 0.785398), "CHEST_JOINT1": (-0.0872665, 1.0472),
    "HEAD_JOINT0": (-0.785398, 0.785398), "HEAD_JOINT1": (-0.523599, 0.785398),
    "RARM_JOINT0": (-3.14159, 1.0472), "RARM_JOINT1": (-1.65806, 0.174533),
    "RARM_JOINT2": (-1.6057, 1.6057), "RARM_JOINT3": (-2.3911, 0.0349066),
    "RARM_JOINT4": (-1.6057, 1.6057), "RARM_JOINT5": (-1.6057, 1.6057),
    "LARM_JOINT0": (-3.14159, 1.0472), "LARM_JOINT1": (-0.174533, 1.65806),
    "LARM_JOINT2": (-1.6057, 1.6057), "LARM_JOINT3": (-2.3911, 0.0349066),
    "LARM_JOINT4": (-1.6057, 1.6057), "LARM_JOINT5": (-1.6057, 1.6057),
}

# (capsule link name, parent link, centre in the parent frame, rpy, radius, cylinder length)
CAPSULES = []


def _fmt(values) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _inertia(mass: float, radius: float, length: float) -> str:
    # solid cylinder along z: a plausible, positive-definite tensor, enough for a kinematic model
    ixx = mass * (3 * radius**2 + length**2) / 12
    izz = mass * radius**2 / 2
    return f'<inertia ixx="{ixx:.6g}" iyy="{ixx:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/>'


def _link(name: str, kind: str | None = None) -> str:
    if kind is None:
        return f'  <link name="{name}"/>\n'
    mass, com, radius, length = MASSES[kind]
    return (
        f'  <link name="{name}">\n'
        f'    <inertial><origin xyz="{_fmt(com)}" rpy="0 0 0"/><mass value="{mass:.6g}"/>'
        f"{_inertia(mass, radius, length)}</inertial>\n"
        f"  </link>\n"
    )


def _joint(name, parent, child, xyz=(0, 0, 0), axis=None, kind="revolute") -> str:
    text = f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/><child link="{child}"/>\n'
    text += f'    <origin xyz="{_fmt(xyz)}" rpy="0 0 0"/>\n'
    if axis is not None:
        text += f'    <axis xyz="{axis}"/>\n'
    if kind == "revolute":
        lo, hi = LIMITS[name]
        text += f'    <limit lower="{lo}" upper="{hi}" effort="100" velocity="4"/>\n'
    return text + "  </joint>\n"


def _capsule(name, parent, centre, rpy, radius, length) -> str:
    CAPSULES.append(name)
    return (
        f'  <link name="{name}">\n'
        # explicit zero mass: without an inertial PyBullet would give the link 1 kg
        f'    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0"/>'
        f'<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>\n'
        f'    <collision><origin xyz="0 0 0" rpy="0 0 0"/>'
        f'<geometry><capsule radius="{radius:.6g}" length="{length:.6g}"/></geometry></collision>\n'
        f"  </link>\n"
        f'  <joint name="{name}_fixed" type="fixed">\n    <parent link="{parent}"/><child link="{name}"/>\n'
        f'    <origin xyz="{_fmt(centre)}" rpy="{_fmt(rpy)}"/>\n  </joint>\n'
    )


def _chain(parts: list[str], parent: str, joints: list[tuple]) -> str:
    """joints: (joint name, child link, mass key, offset from the parent joint, axis)."""
    for name, child, kind, xyz, axis in joints:
        parts.append(_link(child, kind))
        parts.append(_joint(name, parent, child, xyz, axis))
        parent = child
    return parent


def build() -> str:
    CAPSULES.clear()
    half_pi = math.pi / 2
    parts = ['<?xml version="1.0"?>\n<!-- generated by make_urdf.py: HRP-2-class stand-in, not HRP-2 -->\n']
    parts.append('<robot name="hrp2_standin">\n')
    parts.append(_link("BODY", "BODY"))
    parts.append(_capsule("BODY_capsule", "BODY", (0, 0, 0.04), (half_pi, 0, 0), 0.11, 0.10))
    for side, sign in (("R", -1), ("L", 1)):
        leg = f"{side}LEG"
        _chain(parts, "BODY", [
            (f"{leg}_JOINT0", f"{leg}_LINK0", "LEG_LINK0", (0, sign * HIP_Y, 0), Z),
            (f"{leg}_JOINT1", f"{leg}_LINK1", "LEG_LINK1", (0, 0, 0), X),
            (f"{leg}_JOINT2", f"{leg}_LINK2", "LEG_LINK2", (0, 0, 0), Y),
            (f"{leg}_JOINT3", f"{leg}_LINK3", "LEG_LINK3", (0, 0, -THIGH), Y),
            (f"{leg}_JOINT4", f"{leg}_LINK4", "LEG_LINK4", (0, 0, -SHANK), Y),
            (f"{leg}_JOINT5", f"{leg}_LINK5", "LEG_LINK5", (0, 0, 0), X),
        ])
        parts.append(_capsule(f"{leg}_LINK2_capsule", f"{leg}_LINK2", (0, 0, -0.15), (0, 0, 0), 0.05, 0.20))
        parts.append(_capsule(f"{leg}_LINK3_capsule", f"{leg}_LINK3", (0, 0, -0.15), (0, 0, 0), 0.045, 0.21))
        parts.append(_capsule(f"{leg}_LINK5_capsule", f"{leg}_LINK5", (0.015, 0, -0.065), (0, half_pi, 0),
                              0.04, 0.15))
    chest = _chain(parts, "BODY", [
        ("CHEST_JOINT0", "CHEST_LINK0", "CHEST_LINK0", (0, 0, CHEST_Z), Z),
        ("CHEST_JOINT1", "CHEST_LINK1", "CHEST_LINK1", (0, 0, 0), Y),
    ])
    parts.append(_capsule("CHEST_LINK1_capsule", chest, (-0.02, 0, 0.22), (0, 0, 0), 0.15, 0.16))
    head = _chain(parts, chest, [
        ("HEAD_JOINT0", "HEAD_LINK0", "HEAD_LINK0", (0, 0, NECK_Z), Z),
        ("HEAD_JOINT1", "HEAD_LINK1", "HEAD_LINK1", (0, 0, 0), Y),
    ])
    parts.append(_capsule("HEAD_LINK1_capsule", head, (0.02, 0, 0.17), (0, 0, 0), 0.12, 0.10))
    for side, sign in (("R", -1), ("L", 1)):
        arm = f"{side}ARM"
        _chain(parts, chest, [
            (f"{arm}_JOINT0", f"{arm}_LINK0", "ARM_LINK0", (0, sign * SHOULDER_Y, SHOULDER_Z), Y),
            (f"{arm}_JOINT1", f"{arm}_LINK1", "ARM_LINK1", (0, 0, 0), X),
            (f"{arm}_JOINT2", f"{arm}_LINK2", "ARM_LINK2", (0, 0, 0), Z),
            (f"{arm}_JOINT3", f"{arm}_LINK3", "ARM_LINK3", (0, 0, -UPPER_ARM), Y),
            (f"{arm}_JOINT4", f"{arm}_LINK4", "ARM_LINK4", (0, 0, -FOREARM), Z),
            (f"{arm}_JOINT5", f"{arm}_LINK5", "ARM_LINK5", (0, 0, 0), Y),
        ])
        parts.append(_capsule(f"{arm}_LINK2_capsule", f"{arm}_LINK2", (0, 0, -0.125), (0, 0, 0), 0.06, 0.13))
        parts.append(_capsule(f"{arm}_LINK3_capsule", f"{arm}_LINK3", (0, 0, -0.125), (0, 0, 0), 0.05, 0.15))
        parts.append(_capsule(f"{arm}_LINK5_capsule", f"{arm}_LINK5", (0, 0, -0.09), (0, 0, 0), 0.045, 0.07))
    parts.append("</robot>\n")
    return "".join(parts)


def main() -> None:
    out = Path(__file__).with_name("hrp2_standin.urdf")
    out.write_text(build())


if __name__ == "__main__":
    main()
