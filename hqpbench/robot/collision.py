"""Closest points between robot links and obstacles, with the distance gradient rows.

For a pair (A, B) with closest points p_A, p_B and unit normal n from B toward A, the distance
d = n^T (p_A - p_B) has gradient ``n^T (J_A(p_A) - J_B(p_B))`` (J_B = 0 for an obstacle), the
row of the velocity damper of eq. (19)-(20).

PyBullet facts handled here (measured on 3.2.7 and re-checked in the tests):
- ``normalOnB`` points from B toward A; the distance is negative when the shapes penetrate,
  and nothing comes back beyond the query distance, so the query distance is large;
- for two links of one body where exactly one has a compound shape (several shapes or an
  offset collision origin), PyBullet returns that link as A whichever order is asked: the
  result is swapped back here;
- cylinders are exact only with ``URDF_USE_IMPLICIT_CYLINDER`` (set when the model loads) or
  when created as a primitive, as the obstacles here are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import RobotModelError
from .model import RobotModel

SHAPES = {
    "sphere": ("radius",),
    "capsule": ("radius", "length"),
    "cylinder": ("radius", "length"),
    "box": ("half_extents",),
    "plane": (),
}
QUERY_DISTANCE = 100.0  # [m] beyond this PyBullet returns nothing


def geometry_type(pb, shape: str) -> int:
    """PyBullet's GEOM_* constant of a shape name of SHAPES."""
    return {"sphere": pb.GEOM_SPHERE, "capsule": pb.GEOM_CAPSULE, "cylinder": pb.GEOM_CYLINDER,
            "box": pb.GEOM_BOX, "plane": pb.GEOM_PLANE}[shape]


def _is_compound(shapes) -> bool:
    """Several shapes, or one with an offset collision origin (PyBullet's swapped-points case)."""
    if len(shapes) != 1:
        return len(shapes) > 1
    position, orientation = np.asarray(shapes[0][5]), np.asarray(shapes[0][6])
    return bool(np.any(position != 0) or np.any(orientation != [0, 0, 0, 1]))


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle; capsules and cylinders lie along their own z axis.

    ``length`` is the cylindrical part (a capsule's total length is length + 2 radius); a
    plane passes through ``position`` with normal ``rotation @ z``.
    """

    name: str
    shape: str
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0
    length: float = 0.0
    half_extents: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise RobotModelError(f"obstacle {self.name!r}: unknown shape {self.shape!r}; "
                                  f"valid shapes: {', '.join(SHAPES)}")
        for key in SHAPES[self.shape]:
            value = np.asarray(getattr(self, key), dtype=float)
            if not np.all(np.isfinite(value)) or np.any(value <= 0):
                raise RobotModelError(f"obstacle {self.name!r}: {key} must be > 0, got {getattr(self, key)!r}")


@dataclass(frozen=True)
class Proximities:
    """Closest points of k pairs, all in the world frame."""

    distance: np.ndarray  # (k,) [m], negative when penetrating
    point_a: np.ndarray  # (k, 3) on A
    point_b: np.ndarray  # (k, 3) on B
    normal: np.ndarray  # (k, 3) unit, from B toward A
    gradient: np.ndarray  # (k, nq) d distance / dq


class CollisionWorld:
    """Obstacles placed in the robot's PyBullet client and the pairs to check."""

    def __init__(self, model: RobotModel, obstacles: tuple[Obstacle, ...] = ()):
        self.model = model
        self._pb = model._pb
        self._obstacle_body: dict[str, int] = {}
        # every link's collision shapes, read once: whether it has geometry, whether it is compound
        self._shapes = {name: self._pb.getCollisionShapeData(model.body, model.pybullet_link(name),
                                                             physicsClientId=model.client)
                        for name in model.link_names}
        self._compound = {name: _is_compound(shapes) for name, shapes in self._shapes.items()}
        self.aliases = self._aliases()
        for obstacle in obstacles:
            self.add_obstacle(obstacle)

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        return tuple(self._obstacle_body)

    def has_geometry(self, link: str) -> bool:
        self.model.link_row(link)  # unknown names fail here, listing the valid ones
        return bool(self._shapes[link])

    def _aliases(self) -> dict[str, str]:
        """Link without geometry -> the one link with geometry fixed to it (a URDF that hangs
        each shape on a fixed child link, as the shipped humanoid's ``<link>_capsule``)."""
        model = self.model
        moved = {int(r) for r in model._child_row}
        fixed_children: dict[int, list[int]] = {}
        for row, parent in enumerate(model.parent_row):
            if parent >= 0 and row not in moved:
                fixed_children.setdefault(parent, []).append(row)
        out = {}
        for row, name in enumerate(model.link_names):
            if self._shapes[name]:
                continue
            carriers, todo = [], list(fixed_children.get(row, ()))
            while todo:  # every link rigidly attached below this one
                child = todo.pop()
                if self._shapes[model.link_names[child]]:
                    carriers.append(model.link_names[child])
                todo += fixed_children.get(child, ())
            if len(carriers) == 1:
                out[name] = carriers[0]
        return out

    def geometry_names(self) -> tuple[str, ...]:
        """The names a collision pair may use: links with geometry, then the aliases."""
        return tuple(n for n in self.model.link_names if self._shapes[n]) + tuple(self.aliases)

    def resolve(self, name: str) -> str:
        """The link whose geometry a pair's name means (itself, or the one it carries)."""
        return self.aliases.get(name, name)

    def add_obstacle(self, obstacle: Obstacle) -> None:
        if obstacle.name in self._obstacle_body or obstacle.name in self.model._link_row:
            raise RobotModelError(f"obstacle name {obstacle.name!r} is already used")
        pb, cid = self._pb, self.model.client
        kind = geometry_type(pb, obstacle.shape)
        kwargs = {"radius": obstacle.radius, "height": obstacle.length, "halfExtents": obstacle.half_extents,
                  "planeNormal": [0, 0, 1]}
        shape = pb.createCollisionShape(kind, physicsClientId=cid, **kwargs)
        quat = pb.getQuaternionFromEuler(obstacle.rpy)
        body = pb.createMultiBody(0, shape, basePosition=obstacle.position, baseOrientation=quat,
                                  physicsClientId=cid)
        self._obstacle_body[obstacle.name] = body

    def _side(self, name: str) -> tuple[int, int, int | None]:
        """(body, PyBullet link, model link row or None for an obstacle)."""
        if name in self._obstacle_body:
            return self._obstacle_body[name], -1, None
        if name in self.model._link_row:
            name = self.resolve(name)
            row = self.model.link_row(name)
            if not self.has_geometry(name):
                exc = RobotModelError(f"link {name!r} has no collision geometry; names with geometry: "
                                      f"{', '.join(self.geometry_names())}")
                exc.unknown = name
                raise exc
            return self.model.body, row - 1, row
        from ..yamlio import did_you_mean

        valid = self.geometry_names() + self.obstacle_names
        exc = RobotModelError(f"unknown link or obstacle {name!r}; {did_you_mean(name, valid)}valid names: "
                              f"{', '.join(self.model.link_names + self.obstacle_names)}")
        exc.unknown = name
        raise exc

    def compile_pairs(self, pairs) -> tuple[tuple, ...]:
        """Check names once and resolve them to PyBullet ids: (body, link, row, body, link, row, swap)."""
        compiled = []
        for pair in pairs:
            a, b = (self.resolve(name) for name in pair)
            body_a, link_a, row_a = self._side(a)
            if row_a is None:
                raise RobotModelError(f"pair ({a}, {b}): the first name must be a robot link")
            body_b, link_b, row_b = self._side(b)
            swap = row_b is not None and self._compound[b] and not self._compound[a]
            compiled.append((body_a, link_a, row_a, body_b, link_b, -1 if row_b is None else row_b, swap))
        return tuple(compiled)

    def distances(self, pairs) -> np.ndarray:
        """Signed distances (k,) of compiled pairs at the current configuration, without the
        gradient rows (for sampling many configurations)."""
        query, cid = self._pb.getClosestPoints, self.model.client
        out = np.empty(len(pairs))
        for k, (body_a, link_a, _, body_b, link_b, _, _) in enumerate(pairs):
            hits = query(body_a, body_b, QUERY_DISTANCE, linkIndexA=link_a, linkIndexB=link_b, physicsClientId=cid)
            out[k] = min(h[8] for h in hits) if hits else np.inf
        return out

    def closest_points(self, pairs) -> Proximities:
        """Closest points and gradient rows of (robot link, robot link or obstacle) pairs, at the
        model's current configuration; ``pairs`` are names or the output of :meth:`compile_pairs`."""
        if pairs and isinstance(pairs[0][0], str):
            pairs = self.compile_pairs(pairs)
        query, cid = self._pb.getClosestPoints, self.model.client
        rows = []
        for body_a, link_a, _, body_b, link_b, _, swap in pairs:
            hits = query(body_a, body_b, QUERY_DISTANCE, linkIndexA=link_a, linkIndexB=link_b, physicsClientId=cid)
            if not hits:
                raise RobotModelError(f"pair {len(rows)} is farther apart than {QUERY_DISTANCE} m")
            hit = min(hits, key=lambda h: h[8]) if len(hits) > 1 else hits[0]
            # swap: PyBullet put the compound link first
            rows.append(hit[6] + hit[5] + hit[7] + (-1.0,) if swap else hit[5] + hit[6] + hit[7] + (1.0,))
            rows[-1] += (hit[8],)
        data = np.array(rows).reshape(len(pairs), 11)
        pa, pb_, normal = data[:, 0:3], data[:, 3:6], data[:, 6:9] * data[:, 9:10]
        distance = data[:, 10]
        rows_a = np.array([c[2] for c in pairs], dtype=int)
        rows_b = np.array([c[5] for c in pairs], dtype=int)
        jac = self.model.point_jacobians(rows_a, pa)
        self_pairs = rows_b >= 0
        if self_pairs.any():
            jac[self_pairs] -= self.model.point_jacobians(rows_b[self_pairs], pb_[self_pairs])
        gradient = np.einsum("ki,kij->kj", normal, jac)
        return Proximities(distance, pa, pb_, normal, gradient)

    def close(self) -> None:
        for body in self._obstacle_body.values():
            self._pb.removeBody(body, physicsClientId=self.model.client)
        self._obstacle_body.clear()
