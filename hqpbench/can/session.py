"""CAN settings (the experiment's ``can:`` section or the command line), and the recorders of ``--log``."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from ..exceptions import CanBusError
from .bus import DEFAULT_CHANNELS, BusConfig, RecordingBus, open_bus
from .buses import BusGroup

LOG_SUFFIXES = (".log", ".asc", ".blf")


@dataclass(frozen=True)
class CanSettings:
    bus: BusConfig = field(default_factory=BusConfig)
    dbc: str | None = None  # a user's DBC; None: the default protocol from the joint limits
    mapping: dict = field(default_factory=dict)  # joint -> {command, state, position, velocity, counter}
    log: str | None = None  # record the frames sent: .log (candump), .asc, .blf
    speed: float | None = 1.0  # real time x speed; None: as fast as possible
    reply_every: int | None = None  # the joint side answers every n-th step (the streamer measures latency)
    reply_joints: int | None = None  # joint states per answer, taken in turn (None: all)
    allow_coarse: bool = False  # accept a position step coarser than protocol.COARSEST_POSITION_STEP
    profile: str = "dbc"  # a profile's name (hqpbench.can.profiles): dbc, fd, cia402 or a plugin's
    eds: str | None = None  # cia402: the drives' EDS; None: generated from the joints (hqpbench eds)
    drives: dict = field(default_factory=dict)  # cia402: joint -> {node, counts_per_rad, direction, offset}
    closed_loop: bool = False  # each step starts from the joints' measured positions (docs/can.md)
    max_missing: int = 3  # closed loop: cycles a joint's answer may miss (its last one held) before the run fails
    answer_timeout: float = 0.1  # [s] closed loop: how long a cycle's answers are waited for
    drive_model: dict = field(default_factory=dict)  # the emulator's drive model (can.drive_model)
    drive_models: dict = field(default_factory=dict)  # joint pattern -> drive model keys over it
    seed: int = 0  # the emulator's measurement noise and frame losses
    drop_rate: float = 0.0  # the emulator loses each answer frame with this probability
    answer_delay: float = 0.0  # [s] the emulator sends each cycle's answers this long after its SYNC
    fault: tuple | None = None  # cia402: (node, cycle, "fault" | "heartbeat") the emulated drives inject
    buses: tuple = ()  # several buses (can.buses): BusGroup(channel, joint patterns) each; () one bus

    @classmethod
    def from_section(cls, section: dict, **overrides) -> CanSettings:
        """Settings from an experiment's validated ``can:`` section, then the command line's
        values over them (None: not given)."""
        bus = BusConfig(**{k: section[k] for k in ("interface", "channel", "bitrate", "fd", "data_bitrate")
                           if k in section})
        base = cls(bus=bus, dbc=section.get("dbc"), mapping=section.get("mapping", {}), log=section.get("log"),
                   speed=section.get("speed", 1.0), reply_every=section.get("reply_every"),
                   allow_coarse=section.get("allow_coarse", False), profile=section.get("profile", "dbc"),
                   eds=section.get("eds"), drives=section.get("drives", {}),
                   closed_loop=section.get("closed_loop", False), max_missing=section.get("max_missing", 3),
                   answer_timeout=section.get("answer_timeout", 0.1), drive_model=section.get("drive_model", {}),
                   drive_models=section.get("drive_models", {}), seed=section.get("seed", 0),
                   drop_rate=section.get("drop_rate", 0.0), answer_delay=section.get("answer_delay", 0.0),
                   fault=section.get("fault"),
                   buses=tuple(BusGroup(b["channel"], tuple(b["joints"])) for b in section.get("buses", ())))
        return base.overridden(**overrides).check_profile()

    def check_profile(self) -> CanSettings:
        """Refuse the options the profile does not read (one CanConfigError, exit 2) rather
        than ignore them; an unknown profile is one line listing the valid ones."""
        from .profiles import get_profile

        get_profile(self.profile).check_settings(self)
        return self

    def overridden(self, **values) -> CanSettings:
        bus = {k: values.pop(k) for k in ("interface", "channel", "bitrate", "fd", "data_bitrate")
               if values.get(k) is not None}
        values = {k: v for k, v in values.items() if v is not None}
        if "interface" in bus and "channel" not in bus and bus["interface"] != self.bus.interface \
                and self.bus.channel == DEFAULT_CHANNELS.get(self.bus.interface):
            bus["channel"] = None  # the old interface's default channel means nothing on the new one
        return replace(self, bus=replace(self.bus, **bus), **values)


def recorder(path: str | None):
    if path is None:
        return []
    import can

    if Path(path).suffix.lower() not in LOG_SUFFIXES:
        raise CanBusError(f"--log {path}: give a file ending in {', '.join(LOG_SUFFIXES)} "
                          "(candump .log, Vector .asc, .blf)")
    try:
        logger = can.Logger(path)
    except (OSError, ValueError) as exc:
        raise CanBusError(f"cannot record to {path}: {exc}") from None
    return [_NumberedChannel(logger) if Path(path).suffix.lower() == ".blf" else logger]


class _NumberedChannel:
    """BLF stores a channel as a number: python-can takes the digits a channel name ends with,
    so a name like 'bench-2d323141' became 323142 and overflowed its 16 bits (a random test
    failure). Frames reach the BLF writer without a channel name: it then writes channel 1."""

    def __init__(self, writer):
        self.writer = writer

    def on_message_received(self, msg) -> None:
        import can

        self.writer.on_message_received(can.Message(
            timestamp=msg.timestamp, arbitration_id=msg.arbitration_id, is_extended_id=msg.is_extended_id,
            is_rx=msg.is_rx, dlc=msg.dlc, data=msg.data, is_fd=msg.is_fd, bitrate_switch=msg.bitrate_switch))

    def stop(self) -> None:
        self.writer.stop()


def open_recorded(settings: CanSettings):
    """The settings' bus, its sent frames recorded to ``settings.log`` when one is given."""
    recorders = recorder(settings.log)  # a bad file name is refused before the bus opens
    bus = open_bus(settings.bus)
    return RecordingBus(bus, recorders) if recorders else bus
