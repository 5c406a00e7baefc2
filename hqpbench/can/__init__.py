"""CAN streaming of joint commands: the DBC protocol, python-can buses, replay and live streaming,
recording, and a joint-side emulator. Never imports the solver or the control loop: it consumes
joint commands from run folders or from a callback (ARCHITECTURE.md)."""

from .bus import BusConfig, open_bus
from .joint_sim import JointSimulator
from .protocol import CommandProtocol, default_database
from .streamer import Streamer
from .trajectory import JointTrajectory

__all__ = ["BusConfig", "CommandProtocol", "JointSimulator", "JointTrajectory", "Streamer", "default_database",
           "open_bus"]
