"""CAN streaming of joint commands: profiles (hqpbench's DBC protocol, CAN FD, CiA 402, and
plugins'), python-can buses, replay and live streaming, recording, and the joints' emulators.
Never imports the solver or the control loop: it consumes joint commands from run folders or
from a callback (docs/architecture.md)."""

from .bus import BusConfig, open_bus
from .joint_sim import JointSimulator
from .live import LiveStream, serve
from .profile import CanProfile, Joints
from .profiles import get_profile, profile_names
from .protocol import CommandProtocol, default_database
from .session import CanSettings
from .stats import StreamStats
from .streamer import Pacer, Streamer
from .trajectory import JointTrajectory

__all__ = ["BusConfig", "CanProfile", "CanSettings", "CommandProtocol", "JointSimulator", "JointTrajectory", "Joints",
           "LiveStream", "Pacer", "StreamStats", "Streamer", "default_database", "get_profile", "open_bus",
           "profile_names", "serve"]
