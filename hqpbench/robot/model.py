"""A kinematic robot in PyBullet DIRECT mode: configuration, forward kinematics, Jacobians, CoM.

PyBullet computes the link poses (one ``getLinkStates`` call per update); Jacobians are then
assembled from the joint axes and origins it returns, ``J_v = a x (p - o)`` and ``J_w = a``
for revolute joints and ``J_v = a`` for prismatic ones, all in the world frame and
vectorised over points. This is the same geometric Jacobian as ``p.calculateJacobian``
(the tests compare both, and finite differences) but one call for any number of points,
which the 33 collision pairs of every control step need.

The configuration vector is ``q = (free-flyer, actuated joints)``: with a floating base the
six virtual joints ``base_tx, base_ty, base_tz, base_rz, base_ry, base_rx`` come first
(position [m], then yaw-pitch-roll [rad], R_base = Rz Ry Rx), then the URDF's movable
joints in document order.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np

from .._c_output import c_output_silenced
from ..exceptions import InputFileError, RobotModelError
from . import urdf as urdf_io
from .description import RobotDescription, load_description

_MOVABLE = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}
LIMIT_TOLERANCE = 1e-6  # [rad or m] slack on joint limits when a configuration is checked
#: the speed bound of a joint whose URDF gives no velocity limit (or 0) and whose description
#: names none (max_velocity): about what the drives of a human-sized arm reach
DEFAULT_MAX_VELOCITY = {"revolute": 3.0, "prismatic": 1.0}  # [rad/s], [m/s]


def _quaternion_coefficients() -> np.ndarray:
    # R (flattened, 9) as a linear map of the products q_a q_b (16) of a unit quaternion (x, y, z, w)
    coef = np.zeros((4, 4, 9))
    x, y, z, w = range(4)
    terms = {
        0: [(1, w, w), (1, x, x), (-1, y, y), (-1, z, z)], 1: [(2, x, y), (-2, z, w)], 2: [(2, x, z), (2, y, w)],
        3: [(2, x, y), (2, z, w)], 4: [(1, w, w), (-1, x, x), (1, y, y), (-1, z, z)], 5: [(2, y, z), (-2, x, w)],
        6: [(2, x, z), (-2, y, w)], 7: [(2, y, z), (2, x, w)], 8: [(1, w, w), (-1, x, x), (-1, y, y), (1, z, z)],
    }
    for entry, products in terms.items():
        for c, i, j in products:
            coef[i, j, entry] += c
    return coef.reshape(16, 9)


_QUAT_COEF = _quaternion_coefficients()
_LEVI_CIVITA = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[_i, _j, _k], _LEVI_CIVITA[_i, _k, _j] = 1.0, -1.0


def quaternions_to_matrices(quats: np.ndarray) -> np.ndarray:
    """(k, 4) unit quaternions (x, y, z, w), PyBullet's order -> (k, 3, 3) rotation matrices."""
    outer = (quats[:, :, None] * quats[:, None, :]).reshape(-1, 16)
    return (outer @ _QUAT_COEF).reshape(-1, 3, 3)


def _names_error(kind: str, name: str, valid) -> RobotModelError:
    from ..yamlio import did_you_mean

    exc = RobotModelError(f"unknown {kind} {name!r}; {did_you_mean(str(name), valid)}valid {kind}s: "
                          f"{', '.join(valid)}")
    exc.unknown = name  # the experiment builder names the key that holds it
    return exc


class RobotModel:
    """One robot loaded in its own headless PyBullet client.

    Call :meth:`update` with a configuration, then read poses and Jacobians; they all refer to
    the configuration of the last update.
    """

    def __init__(self, description: RobotDescription):
        self.description = description
        source = Path(description.urdf)
        structure = urdf_io.load(source, floating=description.floating)
        tree, loaded = structure.tree, structure.load_path
        self.expanded_joints = structure.expanded  # URDF joint -> its one-degree columns of q
        self.mimic_joints = structure.mimic  # joint -> (master, multiplier, offset), not enforced
        with c_output_silenced((1, 2)):  # PyBullet's build banner and URDF warnings
            import pybullet

            self._pb = pybullet
            self.client = pybullet.connect(pybullet.DIRECT)
            try:
                self.body = pybullet.loadURDF(
                    str(loaded), useFixedBase=True, flags=pybullet.URDF_USE_IMPLICIT_CYLINDER,
                    physicsClientId=self.client,
                )
            except pybullet.error as exc:
                pybullet.disconnect(self.client)
                raise InputFileError(str(source), "urdf", f"PyBullet cannot load it: {exc}") from None
            finally:
                structure.discard()
        try:
            self._read_structure(tree)
            self._check_description()
        except Exception:
            self.close()
            raise
        self._q = np.zeros(self.nq)
        self.revision = 0
        self._poses, self._com = {}, None  # per configuration (reset by update)
        self.update(self.neutral(), check_limits=False)

    @classmethod
    def from_file(cls, path: str | Path, floating: bool | None = None) -> RobotModel:
        """Load a description YAML, or a bare URDF (fixed base unless ``floating``)."""
        path = Path(path)
        if path.suffix.lower() in (".yaml", ".yml"):
            return cls(load_description(path))
        return cls(RobotDescription.for_urdf(path, floating=bool(floating)))

    # -- structure -------------------------------------------------------------------------
    def _read_structure(self, tree) -> None:
        pb, body, cid = self._pb, self.body, self.client
        n_links = pb.getNumJoints(body, physicsClientId=cid)
        infos = [pb.getJointInfo(body, j, physicsClientId=cid) for j in range(n_links)]
        root = urdf_io.root_link(tree)
        # row 0 is the base link (PyBullet index -1), row j+1 is PyBullet link j
        self.link_names = (root,) + tuple(info[12].decode() for info in infos)
        self._link_row = {name: i for i, name in enumerate(self.link_names)}
        parent_row = [-1] + [info[16] + 1 for info in infos]
        self.parent_row = tuple(parent_row)  # link row -> its parent's row (-1 for the root)

        kinds = {j.get("name"): j.get("type") for j in urdf_io.joints(tree)}
        # document order; a free-flyer's joints are the tree's first
        order = [name for name, kind in kinds.items() if kind in _MOVABLE]
        by_name = {info[1].decode(): info for info in infos}
        axes = urdf_io.joint_axes(tree)

        self.joint_names = tuple(order)
        self.nq = len(order)
        self.n_virtual = 6 if self.description.floating else 0
        self._pb_joint = [by_name[name][0] for name in order]
        self._child_row = np.array([by_name[name][0] + 1 for name in order])
        self._local_axis = np.array([axes[name] for name in order])  # (nq, 3)
        self._revolute = np.array([_MOVABLE[kinds[name]] == "revolute" for name in order])
        lower, upper, velocity = np.full(self.nq, -np.inf), np.full(self.nq, np.inf), np.full(self.nq, np.inf)
        for i, name in enumerate(order[self.n_virtual:], start=self.n_virtual):
            lo, hi, vmax = by_name[name][8], by_name[name][9], by_name[name][11]
            if kinds[name] != "continuous" and lo <= hi:
                lower[i], upper[i] = lo, hi
            if vmax > 0:
                velocity[i] = vmax
        self.lower, self.upper, self.velocity_limit = lower, upper, velocity
        # the speed bound the joint_limits task keeps: the description's max_velocity, else the
        # URDF's velocity limit, else DEFAULT_MAX_VELOCITY; the free-flyer's are the task's keys
        given = self.description.max_velocity
        max_velocity = np.full(self.nq, np.inf)
        for i, name in enumerate(order[self.n_virtual:], start=self.n_virtual):
            kind = "revolute" if self._revolute[i] else "prismatic"
            bound = given.get(name, given.get("*"))
            max_velocity[i] = bound if bound is not None else (velocity[i] if np.isfinite(velocity[i])
                                                               else DEFAULT_MAX_VELOCITY[kind])
        self.max_velocity = max_velocity
        for arr in (self.lower, self.upper, self.velocity_limit, self.max_velocity):
            arr.flags.writeable = False

        # ancestors[r, i]: joint i moves link row r
        ancestors = np.zeros((len(self.link_names), self.nq), dtype=bool)
        joint_of_child = {int(row): i for i, row in enumerate(self._child_row)}
        for r in range(len(self.link_names)):
            s = r
            while s > 0:
                if s in joint_of_child:
                    ancestors[r, joint_of_child[s]] = True
                s = parent_row[s]
        self._ancestors = ancestors

        inertials = urdf_io.inertials(tree)
        self._mass = np.array([inertials[n].mass if n in inertials else 0.0 for n in self.link_names])
        self._com_local = np.array([inertials[n].com if n in inertials else np.zeros(3) for n in self.link_names])
        self.total_mass = float(self._mass.sum())
        self._subtree_mass_matrix = ancestors.T * self._mass[None, :]  # (nq, links): m_r if joint moves r
        self._subtree_mass = self._subtree_mass_matrix.sum(axis=1)
        self._pb_links = list(range(len(self.link_names) - 1))

    def _check_description(self) -> None:
        """Every name in the description exists in the URDF (error names the file and key)."""
        d, source = self.description, self.description.source
        if self.nq == 0:
            raise InputFileError(str(d.urdf), "joint", "the URDF has no movable joint (revolute, continuous or "
                                 "prismatic) and is fixed: nothing to control; give it joints or load it floating")
        for name, spec in d.frames.items():
            if spec.link not in self._link_row:
                raise InputFileError(source, f"frames.{name}.link",
                                     f"unknown link {spec.link!r}; valid links: {', '.join(self.link_names)}")
        for i, pair in enumerate(d.collision_pairs):
            for name in pair:
                if name not in self._link_row:
                    raise InputFileError(source, f"collision_pairs[{i}]",
                                         f"unknown link {name!r}; valid links: {', '.join(self.link_names)}")
        for name in d.half_sitting:
            if name not in self.joint_names:
                raise InputFileError(source, f"half_sitting.{name}",
                                     f"unknown joint; valid joints: {', '.join(self.joint_names)}")
        for name in d.max_velocity:
            if name != "*" and name not in self.joint_names[self.n_virtual:]:
                raise InputFileError(source, f"max_velocity.{name}",
                                     f"unknown joint; valid joints: {', '.join(self.joint_names[self.n_virtual:])}")

    def actuated(self) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
        """Names, lower and upper limits and velocity limits of the joints the robot really has
        (the free-flyer excluded); q[n_virtual:] holds their values."""
        k = self.n_virtual
        return list(self.joint_names[k:]), self.lower[k:], self.upper[k:], self.velocity_limit[k:]

    # -- names -----------------------------------------------------------------------------
    @cached_property
    def frame_names(self) -> tuple[str, ...]:
        return tuple(sorted(self.description.frames)) + self.link_names

    def joint_index(self, name: str) -> int:
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise _names_error("joint", name, self.joint_names) from None

    def link_row(self, name: str) -> int:
        try:
            return self._link_row[name]
        except KeyError:
            raise _names_error("link", name, self.link_names) from None

    def pybullet_link(self, name: str) -> int:
        """PyBullet's link index (-1 for the base) of a link name."""
        return self.link_row(name) - 1

    def frame_spec(self, name: str) -> tuple[int, np.ndarray, np.ndarray]:
        """(link row, origin in the link frame, rotation in the link frame) of a named frame."""
        spec = self.description.frames.get(name)
        if spec is not None:
            return self.link_row(spec.link), spec.xyz, spec.rotation
        if name in self._link_row:
            return self._link_row[name], np.zeros(3), np.eye(3)
        raise _names_error("frame", name, self.frame_names)

    # -- configurations --------------------------------------------------------------------
    def neutral(self) -> np.ndarray:
        """Zero joint angles, clipped into the limits."""
        return np.clip(np.zeros(self.nq), self.lower, self.upper)

    def configuration(self, values: dict[str, float], base: np.ndarray | None = None) -> np.ndarray:
        """A configuration from joint names; joints not named keep ``base`` (default neutral)."""
        q = self.neutral() if base is None else np.array(base, dtype=float)
        for name, value in values.items():
            q[self.joint_index(name)] = value
        return q

    def half_sitting(self) -> np.ndarray:
        return self.configuration(self.description.half_sitting)

    def check_configuration(self, q, check_limits: bool = True) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise RobotModelError(f"configuration has shape {q.shape}; {self.description.name} expects ({self.nq},) "
                                  f"in the order {', '.join(self.joint_names)}")
        bad = np.flatnonzero(~np.isfinite(q))
        if bad.size:
            name = self.joint_names[bad[0]]
            raise RobotModelError(f"configuration entry {name} is {q[bad[0]]}; expected a finite value")
        if check_limits:
            out = np.flatnonzero((q < self.lower - LIMIT_TOLERANCE) | (q > self.upper + LIMIT_TOLERANCE))
            if out.size:
                i = out[0]
                raise RobotModelError(f"joint {self.joint_names[i]} = {q[i]:.6g} is outside its limits "
                                      f"[{self.lower[i]:.6g}, {self.upper[i]:.6g}]")
        return q

    @property
    def q(self) -> np.ndarray:
        q = self._q.copy()
        q.flags.writeable = False
        return q

    def update(self, q, check_limits: bool = True) -> None:
        """Set the configuration and recompute every link pose (one PyBullet FK pass)."""
        q = self.check_configuration(q, check_limits)
        pb = self._pb
        pb.resetJointStatesMultiDof(self.body, self._pb_joint, q[:, None].tolist(), physicsClientId=self.client)
        states = pb.getLinkStates(self.body, self._pb_links, computeForwardKinematics=1, physicsClientId=self.client)
        pos = np.empty((len(self.link_names), 7))
        pos[0] = (0, 0, 0, 0, 0, 0, 1)  # the base is fixed at the origin
        pos[1:] = [s[4] + s[5] for s in states]
        self._q = q.copy()
        self.revision += 1  # lets callers cache per-configuration results
        self._poses = {}  # frame name -> (position, rotation) at this configuration
        self._com = None
        self._link_pos = pos[:, :3]
        self._link_quat = pos[:, 3:]
        self._link_rot = quaternions_to_matrices(pos[:, 3:])
        self._joint_origin = self._link_pos[self._child_row]  # (nq, 3)
        self._joint_axis = axis = np.einsum("kij,kj->ki", self._link_rot[self._child_row], self._local_axis)
        # J_v(p) = a x p - a x o for revolute joints, a for prismatic ones, as one matmul in p:
        # J[k, i, n] = sum_m p[k, m] E[m, i, n] - offset[i, n]
        revolute_axis = axis * self._revolute[:, None]
        e = np.einsum("ijm,nj->min", _LEVI_CIVITA, revolute_axis)  # (3, 3, nq)
        self._jac_e = e.reshape(3, -1)
        self._jac_offset = np.einsum("min,nm->in", e, self._joint_origin) - (axis * ~self._revolute[:, None]).T

    # -- kinematics ------------------------------------------------------------------------
    def link_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        r = self.link_row(name)
        return self._link_pos[r].copy(), self._link_rot[r].copy()

    def link_frames(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World positions (k, 3), rotations (k, 3, 3) and quaternions (k, 4) of link rows (k,)."""
        return self._link_pos[rows], self._link_rot[rows], self._link_quat[rows]

    @cached_property
    def collision_shapes(self):
        """Every ``<collision>`` element of the URDF (``collision_shapes.CollisionShape``), in document order."""
        from .collision_shapes import collision_shapes

        source = Path(self.description.urdf)
        return tuple(collision_shapes(urdf_io.parse(source), source.parent))

    def frame_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation (3, 3) of a named frame or link."""
        pose = self._poses.get(name)
        if pose is None:  # once per frame and configuration: a step asks for each about three times
            r, xyz, rot = self.frame_spec(name)
            pose = self._poses[name] = (self._link_pos[r] + self._link_rot[r] @ xyz, self._link_rot[r] @ rot)
        return pose[0].copy(), pose[1].copy()

    def frame_position(self, name: str) -> np.ndarray:
        return self.frame_pose(name)[0]

    def point_jacobians(self, rows: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(k, 3, nq) world-frame Jacobians of world points (k, 3) fixed on link rows (k,)."""
        jac = (points @ self._jac_e).reshape(-1, 3, self.nq) - self._jac_offset
        return jac * self._ancestors[rows][:, None, :]

    def point_jacobian(self, link: str, point: np.ndarray) -> np.ndarray:
        """(3, nq) Jacobian of a world point fixed on a link."""
        return self.point_jacobians(np.array([self.link_row(link)]), np.asarray(point, float)[None])[0]

    def angular_jacobian(self, link_row: int) -> np.ndarray:
        """(3, nq) world angular-velocity Jacobian of a link row."""
        return (self._joint_axis * (self._revolute & self._ancestors[link_row])[:, None]).T

    def frame_jacobian(self, name: str) -> np.ndarray:
        """(6, nq) world Jacobian of a frame: linear velocity of its origin, then angular velocity."""
        r, _, _ = self.frame_spec(name)
        p = self.frame_position(name)
        return np.vstack([self.point_jacobians(np.array([r]), p[None])[0], self.angular_jacobian(r)])

    def com(self) -> np.ndarray:
        """(3,) centre of mass [m]."""
        if self._com is None:
            self._com = self._link_com().T @ self._mass / self.total_mass
        return self._com.copy()

    def com_jacobian(self) -> np.ndarray:
        """(3, nq) Jacobian of the centre of mass, mass-weighted over links.

        Column j is (M_j / M) a_j x (c_j - o_j), with M_j and c_j the mass and CoM of the links
        that joint j moves: one cross product per joint instead of one Jacobian per link.
        """
        weighted = self._subtree_mass_matrix @ self._link_com()  # (nq, 3) = M_j c_j
        # a x (M_j c_j) - M_j (a x o) for revolute joints; M_j a for prismatic ones
        jac = np.einsum("nm,min->in", weighted, self._jac_e.reshape(3, 3, self.nq))
        return (jac - self._jac_offset * self._subtree_mass) / self.total_mass

    def _link_com(self) -> np.ndarray:
        return self._link_pos + np.einsum("kij,kj->ki", self._link_rot, self._com_local)

    def close(self) -> None:
        if self.client is not None:
            self._pb.disconnect(self.client)
            self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
