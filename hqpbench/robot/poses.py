"""World poses of collision shapes and frames, as a run folder records them at every step.

A shape or frame is fixed on a link at a local pose; its world pose is the link's pose (from
the model's last update) composed with it: ``p = p_link + R_link p_local``, ``quat = quat_link
* quat_local``. Poses are (x, y, z, qx, qy, qz, qw), PyBullet's quaternion order.
"""

from __future__ import annotations

import numpy as np

from .collision_shapes import CollisionShape
from .description import rpy_matrix
from .rotations import matrix_to_quaternion, quaternion_product


class PoseRecorder:
    """World poses of a fixed set of points-with-orientation on links, one vectorised pass a step."""

    def __init__(self, model, rows, xyz, quats):
        self.model = model
        self.rows = np.asarray(rows, dtype=int)
        self.xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
        self.quats = np.asarray(quats, dtype=float).reshape(-1, 4)
        # a * b = M(b) a: the product with each fixed local quaternion as one (4, 4) matrix
        self._right = np.stack([quaternion_product(np.eye(4), np.repeat(b[None], 4, axis=0)).T for b in self.quats]) \
            if len(self.quats) else np.zeros((0, 4, 4))

    @classmethod
    def for_shapes(cls, model, shapes: list[CollisionShape]) -> PoseRecorder:
        return cls(model, [model.link_row(s.link) for s in shapes], [s.xyz for s in shapes],
                   [matrix_to_quaternion(rpy_matrix(s.rpy)) for s in shapes])

    @classmethod
    def for_frames(cls, model, frames) -> PoseRecorder:
        specs = [model.frame_spec(name) for name in frames]
        return cls(model, [s[0] for s in specs], [s[1] for s in specs], [matrix_to_quaternion(s[2]) for s in specs])

    def joined(self, other: PoseRecorder) -> PoseRecorder:
        """One recorder for both sets, in this order."""
        return PoseRecorder(self.model, np.r_[self.rows, other.rows], np.r_[self.xyz, other.xyz],
                            np.r_[self.quats, other.quats])

    def poses(self) -> np.ndarray:
        """(k, 7) world poses at the model's current configuration."""
        if not len(self.rows):
            return np.zeros((0, 7))
        pos, rot, quat = self.model.link_frames(self.rows)
        out = np.empty((len(self.rows), 7))
        out[:, :3] = pos + (rot @ self.xyz[:, :, None])[:, :, 0]
        out[:, 3:] = (self._right @ quat[:, :, None])[:, :, 0]
        return out
