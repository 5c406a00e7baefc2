"""The kinematic layer: a robot in headless PyBullet, its frames, Jacobians, CoM and closest points.

Knows no tasks, levels or solver (ARCHITECTURE.md).
"""

from .collision import CollisionWorld, Obstacle, Proximities
from .description import RobotDescription, load_description
from .known_robots import SHIPPED_ROBOTS, actuated_joints, load_robot
from .model import RobotModel

__all__ = [
    "SHIPPED_ROBOTS",
    "CollisionWorld",
    "Obstacle",
    "Proximities",
    "RobotDescription",
    "RobotModel",
    "actuated_joints",
    "load_description",
    "load_robot",
]
