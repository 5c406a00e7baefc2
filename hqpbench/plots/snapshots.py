"""Posture snapshots (Fig. 5, Fig. 8) rendered headless with PyBullet's software renderer.

Everything comes from the run folder: the collision shapes and obstacles of scene.json, placed
at the world poses recorded at each step; the robot is never loaded, nothing is simulated.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._c_output import c_output_silenced
from ..exceptions import RunFolderError
from ..run_folder import RunFolder
from ..run_folder.derived import quaternion_matrix
from .style import TEXT_WIDTH, pyplot, save

ROBOT_RGBA = (0.62, 0.66, 0.74, 1.0)
OBSTACLE_RGBA = (0.35, 0.25, 0.2, 1.0)
TARGET_RGBA = (0.1, 0.7, 0.2, 1.0)
FIELD_RGBA = (0.9, 0.65, 0.05, 1.0)
IMAGE = (480, 560)  # width, height [px]
GEOMETRY = {"sphere": "GEOM_SPHERE", "capsule": "GEOM_CAPSULE", "cylinder": "GEOM_CYLINDER", "box": "GEOM_BOX",
            "plane": "GEOM_PLANE", "mesh": "GEOM_MESH"}


class RenderedScene:
    """The run's shapes, obstacles, targets and vision fields in a PyBullet DIRECT client of their
    own (primitive shapes only, placed at the recorded poses; the robot is never loaded)."""

    def __init__(self, run: RunFolder):
        import pybullet

        self.run, self.pb = run, pybullet
        scene = run.scene
        self.shape_names, self.shape_poses = run.poses("shapes")
        self.frame_names, self.frame_poses = run.poses("frames")
        self.cid = pybullet.connect(pybullet.DIRECT)
        self.bodies = []
        for shape in scene.shapes:
            body = self._add(shape["type"], shape, ROBOT_RGBA, (0, 0, 0), (0, 0, 0, 1))
            self.bodies.append(body)
        for obstacle in scene.obstacles:
            self._add(obstacle["shape"], obstacle, OBSTACLE_RGBA, obstacle["position"], obstacle["quaternion"])
        for target in scene.targets:
            self._add("sphere", {"radius": 0.03}, TARGET_RGBA, target["position"], (0, 0, 0, 1))
        self.targets = [np.asarray(t["position"], dtype=float) for t in scene.targets]
        self.fields = list(scene.vision_fields)
        self._field_bodies: list[int] = []

    def _add(self, shape, dims, rgba, position, quat):
        pb, cid = self.pb, self.cid
        if shape == "mesh" and not dims.get("mesh"):
            return None  # the mesh file is gone: draw nothing rather than guess
        kwargs = {"radius": dims.get("radius", 0.0), "length": dims.get("length", 0.0),
                  "halfExtents": dims.get("half_extents", (0, 0, 0))}
        if shape == "mesh":
            kwargs = {"fileName": dims["mesh"], "meshScale": dims.get("scale", (1, 1, 1))}
        try:
            visual = pb.createVisualShape(getattr(pb, GEOMETRY[shape]), rgbaColor=rgba, physicsClientId=cid,
                                          **kwargs)
        except pb.error:
            return None
        return pb.createMultiBody(0, -1, visual, basePosition=position, baseOrientation=quat, physicsClientId=cid)

    def place(self, k: int) -> None:
        for body, pose in zip(self.bodies, self.shape_poses[k]):
            if body is not None:
                self.pb.resetBasePositionAndOrientation(body, pose[:3].tolist(), pose[3:].tolist(),
                                                        physicsClientId=self.cid)
        for body in self._field_bodies:
            self.pb.removeBody(body, physicsClientId=self.cid)
        self._field_bodies = [b for field in self.fields for b in self._field_lines(field, k)]

    def _field_lines(self, field: dict, k: int) -> list[int]:
        """The vision field as 8 thin generator lines (the renderer has no transparency)."""
        if field["camera"] not in self.frame_names:
            raise RunFolderError(f"{self.run.path}: frame {field['camera']!r} of the vision field was not recorded")
        pose = self.frame_poses[k, self.frame_names.index(field["camera"])]
        o, rot = pose[:3], quaternion_matrix(pose[3:])
        u = rot @ np.asarray(field["axis"], dtype=float)
        reach = max(((t - o) @ u for t in self.targets), default=1.0) + 0.15
        length = min(float(field["length"]), reach)
        side = np.cross(u, [0.0, 0.0, 1.0])
        side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([0.0, 1.0, 0.0])
        up = np.cross(side, u)
        z = np.array([0.0, 0.0, 1.0])
        axis = np.cross(z, u)
        angle = float(np.arctan2(np.linalg.norm(axis), z @ u))
        axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-9 else np.array([1.0, 0.0, 0.0])
        quat = self.pb.getQuaternionFromAxisAngle(axis.tolist(), angle)  # cylinder z onto u
        bodies = []
        for j in range(8):
            phi = j * np.pi / 4
            offset = field["radius"] * (np.cos(phi) * side + np.sin(phi) * up)
            centre = o + offset + 0.5 * length * u
            bodies.append(self._add("cylinder", {"radius": 0.004, "length": length}, FIELD_RGBA,
                                    centre.tolist(), quat))
        return bodies

    def _camera(self):
        pb = self.pb
        view = pb.computeViewMatrix([2.3, -2.6, 1.6], [0.4, 0.0, 0.75], [0, 0, 1])
        proj = pb.computeProjectionMatrixFOV(36, IMAGE[0] / IMAGE[1], 0.1, 10)
        return view, proj

    def project(self, points) -> np.ndarray:
        """Pixel (column, row) of world points in the image, with the camera of ``image``."""
        view, proj = (np.asarray(m, dtype=float).reshape(4, 4).T for m in self._camera())  # column-major
        p = np.c_[np.asarray(points, dtype=float).reshape(-1, 3), np.ones(len(points))]
        clip = (proj @ view @ p.T).T
        ndc = clip[:, :2] / clip[:, 3:4]
        return np.c_[(ndc[:, 0] + 1) / 2 * IMAGE[0], (1 - ndc[:, 1]) / 2 * IMAGE[1]]

    def image(self) -> np.ndarray:
        pb = self.pb
        view, proj = self._camera()
        w, h, rgb, _, _ = pb.getCameraImage(*IMAGE, view, proj, renderer=pb.ER_TINY_RENDERER,
                                            lightDirection=[1.0, -0.5, 2.0], shadow=0, physicsClientId=self.cid)
        return np.asarray(rgb, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]

    def close(self) -> None:
        self.pb.disconnect(self.cid)


def _cropped(images, marks, margin: int = 12):
    """The images cut to the rows and columns any of them draws on (the same box for all, so
    that the panels keep one scale), the marks shifted alike; and height / width of the box."""
    drawn = np.zeros(images[0].shape[:2], dtype=bool)
    for image in images:
        drawn |= np.any(image[..., :3] < 250, axis=2)
    rows, cols = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
    if not rows.size:
        return images, marks, images[0].shape[0] / images[0].shape[1]
    top, bottom = max(rows[0] - margin, 0), min(rows[-1] + margin + 1, drawn.shape[0])
    left, right = max(cols[0] - margin, 0), min(cols[-1] + margin + 1, drawn.shape[1])
    shifted = [m - np.array([left, top]) if len(m) else m for m in marks]
    return [image[top:bottom, left:right] for image in images], shifted, (bottom - top) / (right - left)


def snapshots(frames, out_dir: Path, formats, name: str, title: str) -> list[Path]:
    """Three frames side by side; ``frames`` is [(run, state index, label)], runs may differ
    (Fig. 5 sets the single-level trade-off beside the prioritized run)."""
    images, scenes, marks = [], {}, []
    try:
        for run, k, _ in frames:
            if id(run) not in scenes:
                with c_output_silenced((1, 2)):
                    scenes[id(run)] = RenderedScene(run)
            scenes[id(run)].place(k)
            images.append(scenes[id(run)].image())
            targets = scenes[id(run)].targets
            marks.append(scenes[id(run)].project(targets) if targets else np.zeros((0, 2)))
    finally:
        for scene in scenes.values():
            scene.close()
    images, marks, height = _cropped(images, marks)
    plt = pyplot()
    fig, axes = plt.subplots(1, len(frames), figsize=(TEXT_WIDTH, 0.6 + (TEXT_WIDTH / len(frames)) * height))
    for i, (ax, image, (run, k, label), mark) in enumerate(zip(axes, images, frames, marks)):
        ax.imshow(image)
        # the target drawn again on top: once reached, the hand hides the rendered sphere
        ax.plot(mark[:, 0], mark[:, 1], "o", ms=7, mfc="none", mec=TARGET_RGBA[:3], mew=1.2)
        ax.set_title(f"({'abc'[i]}) {label}, t = {run.q.data[k, 0]:.2f} s")
        ax.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    columns = {"run": np.array([run.name for run, _, _ in frames]),
               "step": np.array([k for _, k, _ in frames], dtype=float)}
    header = frames[0][0].q.header
    for j, joint in enumerate(header):
        columns[joint] = np.array([run.q.data[k, j] for run, k, _ in frames])
    return save(fig, out_dir, name, formats, columns)


def fig5_frames(prioritized: RunFolder, single: RunFolder | None):
    """The paper's Fig. 5: the start, the single-level trade-off posture, the prioritized end."""
    last = len(prioritized.q.data) - 1
    if single is None:
        return [(prioritized, 0, "initial"), (prioritized, last // 2, "intermediate"), (prioritized, last, "final")]
    return [(prioritized, 0, "initial"), (single, len(single.q.data) - 1, "single level: trade-off"),
            (prioritized, last, "prioritized: final")]


def fig8_frames(run: RunFolder, field: str = "vision field"):
    """Start, the last state before the hand enters the vision field (skirting it), end."""
    last = len(run.q.data) - 1
    residual = run.tasks[field] if field in run.tasks.header else np.zeros(last + 1)
    inside = np.flatnonzero(residual > 0)
    middle = int(inside[0]) - 1 if inside.size and inside[0] > 0 else last // 2
    return [(run, 0, "initial"), (run, middle, "skirting the field" if inside.size else "intermediate"),
            (run, last, "final")]
