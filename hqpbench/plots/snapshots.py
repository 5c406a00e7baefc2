"""Posture snapshots (Fig. 5, Fig. 8) rendered headless with PyBullet's software renderer from
the stored q; nothing is simulated, the robot is only placed at recorded configurations."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._c_output import c_output_silenced
from ..robot import load_robot
from ..robot.collision import geometry_type
from .run_data import RunData
from .style import TEXT_WIDTH, pyplot, save

ROBOT_RGBA = (0.62, 0.66, 0.74, 1.0)
OBSTACLE_RGBA = (0.35, 0.25, 0.2, 1.0)
TARGET_RGBA = (0.1, 0.7, 0.2, 1.0)
FIELD_RGBA = (0.9, 0.65, 0.05, 1.0)
IMAGE = (480, 560)  # width, height [px]


def _targets(config: dict) -> list[list[float]]:
    out = []
    for level in [{"tasks": config.get("constraints", [])}] + list(config.get("levels", [])):
        for task in level.get("tasks", []):
            if task.get("type") in ("position", "attractor") and "target" in task:
                out.append(task["target"])
    return out


def _vision_field(config: dict) -> dict | None:
    for level in config.get("levels", []):
        for task in level.get("tasks", []):
            if task.get("type") == "vision_field":
                return task
    return None


class _Scene:
    def __init__(self, run: RunData):
        self.run = run
        self.model = load_robot(run.config["robot"])
        pb, cid = self.model._pb, self.model.client
        self.pb, self.cid = pb, cid
        for link in range(-1, pb.getNumJoints(self.model.body, physicsClientId=cid)):
            pb.changeVisualShape(self.model.body, link, rgbaColor=ROBOT_RGBA, physicsClientId=cid)
        for obstacle in run.config.get("obstacles", []):
            self._add(obstacle["shape"], obstacle, OBSTACLE_RGBA, obstacle.get("position", (0, 0, 0)),
                      pb.getQuaternionFromEuler(obstacle.get("rpy", (0, 0, 0))))
        for target in _targets(run.config):
            self._add("sphere", {"radius": 0.03}, TARGET_RGBA, target, (0, 0, 0, 1))
        self.field = _vision_field(run.config)
        self._field_bodies: list[int] = []

    def _add(self, shape, dims, rgba, position, quat):
        pb, cid = self.pb, self.cid
        visual = pb.createVisualShape(geometry_type(pb, shape), radius=dims.get("radius", 0.0),
                                      length=dims.get("length", 0.0), halfExtents=dims.get("half_extents", (0, 0, 0)),
                                      rgbaColor=rgba, physicsClientId=cid)
        return pb.createMultiBody(0, -1, visual, basePosition=position, baseOrientation=quat, physicsClientId=cid)

    def place(self, q: np.ndarray) -> None:
        self.model.update(q, check_limits=False)
        if self.field is None or self.model.description.camera is None:
            return
        for body in self._field_bodies:
            self.pb.removeBody(body, physicsClientId=self.cid)
        self._field_bodies = self._field_lines()

    def _field_lines(self) -> list[int]:
        """The vision field as 8 thin generator lines (the renderer has no transparency)."""
        o, rot = self.model.frame_pose(self.model.description.camera.frame)
        u = rot @ self.model.description.camera.axis
        targets = [np.asarray(t, dtype=float) for t in _targets(self.run.config)]
        reach = max(((t - o) @ u for t in targets), default=1.0) + 0.15
        length = min(float(self.field.get("length", 2.0)), reach)
        side = np.cross(u, [0.0, 0.0, 1.0])
        side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([0.0, 1.0, 0.0])
        up = np.cross(side, u)
        z = np.array([0.0, 0.0, 1.0])
        axis = np.cross(z, u)
        angle = float(np.arctan2(np.linalg.norm(axis), z @ u))
        axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-9 else np.array([1.0, 0.0, 0.0])
        quat = self.pb.getQuaternionFromAxisAngle(axis.tolist(), angle)  # cylinder z onto u
        bodies = []
        for k in range(8):
            phi = k * np.pi / 4
            offset = self.field["radius"] * (np.cos(phi) * side + np.sin(phi) * up)
            centre = o + offset + 0.5 * length * u
            bodies.append(self._add("cylinder", {"radius": 0.004, "length": length}, FIELD_RGBA,
                                    centre.tolist(), quat))
        return bodies

    def image(self) -> np.ndarray:
        pb = self.pb
        view = pb.computeViewMatrix([2.3, -2.6, 1.6], [0.4, 0.0, 0.75], [0, 0, 1])
        proj = pb.computeProjectionMatrixFOV(36, IMAGE[0] / IMAGE[1], 0.1, 10)
        w, h, rgb, _, _ = pb.getCameraImage(*IMAGE, view, proj, renderer=pb.ER_TINY_RENDERER,
                                            lightDirection=[1.0, -0.5, 2.0], shadow=0, physicsClientId=self.cid)
        return np.asarray(rgb, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]

    def close(self) -> None:
        self.model.close()


def snapshots(run: RunData, out_dir: Path, formats, name: str, title: str) -> list[Path]:
    q = run.q.data
    steps = [0, (len(q) - 1) // 2, len(q) - 1]
    with c_output_silenced((1, 2)):
        scene = _Scene(run)
    try:
        images = []
        for k in steps:
            scene.place(q[k, 1:])
            images.append(scene.image())
    finally:
        scene.close()
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(TEXT_WIDTH, 2.9))
    for ax, image, k, label in zip(axes, images, steps, ("initial", "intermediate", "final")):
        ax.imshow(image)
        ax.set_title(f"({'abc'[steps.index(k)]}) {label}, t = {q[k, 0]:.2f} s")
        ax.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    columns = {"step": np.array(steps, dtype=float)}
    for j, joint in enumerate(run.q.header):
        columns[joint] = q[steps, j]
    return save(fig, out_dir, name, formats, columns)
