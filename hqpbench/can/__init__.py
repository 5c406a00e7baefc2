"""CAN streaming of joint commands: the DBC protocol, python-can buses, replay and live streaming,
recording, and a joint-side emulator. Never imports the solver or the control loop: it consumes
joint commands from run folders or from a callback (ARCHITECTURE.md)."""

from .bus import BusConfig, open_bus
from .joint_sim import JointSimulator
from .live import LiveStream, drives_beside, emulator_beside, open_cia402
from .protocol import CommandProtocol, default_database
from .session import CanSettings, open_streamer, protocol_for
from .streamer import Pacer, Streamer
from .trajectory import JointTrajectory

__all__ = ["BusConfig", "CanSettings", "CommandProtocol", "JointSimulator", "JointTrajectory", "LiveStream", "Pacer",
           "Streamer", "default_database", "drives_beside", "emulator_beside", "open_bus", "open_cia402",
           "open_streamer", "protocol_for"]
