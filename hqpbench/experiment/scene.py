"""What a run folder's readers draw without the robot: scene.json and the poses recorded per step.

The shapes are the URDF's collision elements, the frames those the tasks act on (hands, the
camera); their world poses are recorded at every step (``robot.poses``), and so are the
closest points of every collision pair, so that snapshots, the viewer and videos never reload
the robot or re-simulate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot.description import rpy_matrix
from ..robot.poses import PoseRecorder
from ..robot.rotations import matrix_to_quaternion
from ..run_folder import Scene
from ..tasks.collision_task import CollisionTask
from ..tasks.registry import task_types
from .builder import Experiment


@dataclass
class SceneRecorder:
    """scene.json's record and what records the poses it names at every state."""

    record: Scene  # scene.json
    shape_names: list[str]
    frame_names: list[str]
    recorder: PoseRecorder  # the shapes, then the frames: one vectorised pass a step
    collision_tasks: tuple = ()  # their closest points are recorded as the pairs stream
    pair_names: tuple = ()  # "task:A|B" of every pair of those tasks, in their order

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(shapes, 7) and (frames, 7) world poses at the model's current configuration."""
        poses = self.recorder.poses()
        return poses[: len(self.shape_names)], poses[len(self.shape_names):]

    def pair_rows(self) -> np.ndarray:
        """(pairs, 7): distance and both closest points of every collision pair, at the current q
        (the tasks' own query of this configuration, cached: no second closest-point pass)."""
        rows = []
        for task in self.collision_tasks:
            prox = task.proximities()
            rows.append(np.hstack([prox.distance[:, None], prox.point_a, prox.point_b]))  # np.c_: 4x the cost
        return np.concatenate(rows) if rows else np.zeros((0, 7))


def _obstacle(o: dict) -> dict:
    rpy = o.get("rpy", (0.0, 0.0, 0.0))
    out = {"name": o["name"], "shape": o["shape"], "position": list(o.get("position", (0.0, 0.0, 0.0))),
           "rpy": list(rpy), "quaternion": matrix_to_quaternion(rpy_matrix(rpy)).tolist()}
    for key in ("radius", "length"):
        if key in o:
            out[key] = o[key]
    if "half_extents" in o:
        out["half_extents"] = list(o["half_extents"])
    return out


def build_scene(exp: Experiment) -> SceneRecorder:
    model, config = exp.model, exp.config
    camera = model.description.camera
    frames: list[str] = []
    items: dict[str, list] = {"targets": [], "gaze": [], "vision_fields": []}  # a plugin may add "markers"
    types = task_types()
    for level in config.levels:
        for spec in level.tasks:  # what each task's type says it adds (plugins too)
            for key, values in types[spec.type].cls.scene_items(spec.params, spec.name, camera).items():
                if key == "frames":
                    for f in values:
                        if f not in frames:
                            frames.append(f)
                else:
                    items.setdefault(key, []).extend(values)
    shapes = list(model.collision_shapes)
    collision = [task for _, task in exp.tasks if isinstance(task, CollisionTask)]
    pairs = [{"name": f"{task.name}:{a}|{b}", "task": task.name, "a": a, "b": b, "d_min": task.d_min}
             for task in collision for a, b in task.pairs]
    known = {key: tuple(items.pop(key, ())) for key in ("targets", "gaze", "vision_fields", "markers")}
    record = Scene(robot=config.robot, floating=model.description.floating, shapes=tuple(s.as_dict() for s in shapes),
                   obstacles=tuple(_obstacle(o) for o in config.obstacles), frames=tuple(frames),
                   camera=None if camera is None else {"frame": camera.frame, "axis": camera.axis.tolist()},
                   pairs=tuple(pairs), extra=items, **known)
    return SceneRecorder(record, [s.name for s in shapes], frames,
                 PoseRecorder.for_shapes(model, shapes).joined(PoseRecorder.for_frames(model, frames)),
                 tuple(collision), tuple(pair["name"] for pair in pairs))
