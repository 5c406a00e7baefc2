"""Tasks: robot state -> rows of a level. Each class is one task of the paper (Section III, VI).

Knows the robot layer and the ``hqp.Level`` type, nothing of YAML or the control loop.
"""

from .attractor_task import AttractorTask
from .base import Task, TaskRows, bounded
from .collision_task import CollisionTask
from .com_task import ComPointTask, ComPolygonTask, convex_hull, support_polygon
from .gaze_task import GazeTask
from .joint_limit_task import JointLimitTask
from .orientation_task import OrientationTask, PoseTask
from .position_task import PositionTask
from .posture_task import PostureTask
from .repulsion_task import RepulsionTask
from .stack_builder import TaskLevel, build_levels
from .vision_field_task import VisionFieldTask

__all__ = [
    "AttractorTask",
    "CollisionTask",
    "RepulsionTask",
    "ComPointTask",
    "ComPolygonTask",
    "GazeTask",
    "JointLimitTask",
    "OrientationTask",
    "PoseTask",
    "PositionTask",
    "PostureTask",
    "Task",
    "TaskLevel",
    "TaskRows",
    "VisionFieldTask",
    "bounded",
    "build_levels",
    "convex_hull",
    "support_polygon",
]
