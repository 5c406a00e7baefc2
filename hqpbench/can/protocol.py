"""The joint-command protocol as data: a DBC database and the mapping of joints onto it.

Default protocol (``default_database``), classic CAN, little endian, 8-byte frames, per cycle:

    JOINT_CMD_<joint>  id 0x100 + i  position int32 x 1e-6 rad  [joint limits]
                                     velocity int16 x 1e-3 rad/s [+-velocity limit]
                                     counter  uint8  (step mod 256)
    SYNC               id 0x080      step uint32, counter uint8, joints uint8
    JOINT_STATE_<joint> id 0x200 + i  same layout: the joint side's answer after each SYNC

The 28 command frames of a step go first and the SYNC frame last: a joint applies its command
when the SYNC of the same counter arrives. Encoding is strict (cantools ``strict=True``): a
command outside the joint's limits is refused, never wrapped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import CanConfigError, CanProtocolError

COMMAND_BASE_ID = 0x100
STATE_BASE_ID = 0x200
SYNC_ID = 0x080
POSITION_SCALE = 1e-6  # [rad] per bit
VELOCITY_SCALE = 1e-3  # [rad/s] per bit
SYNC_MESSAGE = "SYNC"
# Coarsest position step accepted without allow_coarse: 1e-3 rad (0.06 deg). A joint moving at
# 1 rad/s covers 5e-3 rad in one 5 ms step, so a coarser step would quantise a step's motion
# into fewer than five levels; drive encoders resolve far below it (1e-5 rad and finer).
COARSEST_POSITION_STEP = 1e-3


def _cantools():
    import cantools.database as db
    from cantools.database.conversion import BaseConversion

    return db, BaseConversion


def _joint_signals(lower: float, upper: float, vmax: float):
    db, conv = _cantools()
    return [
        db.Signal("position", 0, 32, is_signed=True, conversion=conv.factory(scale=POSITION_SCALE),
                  minimum=float(lower) if np.isfinite(lower) else None,
                  maximum=float(upper) if np.isfinite(upper) else None, unit="rad"),
        db.Signal("velocity", 32, 16, is_signed=True, conversion=conv.factory(scale=VELOCITY_SCALE),
                  minimum=-float(vmax), maximum=float(vmax), unit="rad/s"),
        db.Signal("counter", 48, 8, minimum=0, maximum=255),
    ]


def default_database(joints, lower, upper, velocity_limit):
    """The default DBC database for joints with position limits and velocity limits."""
    db, _ = _cantools()
    joints = list(joints)
    if len(joints) > 0xFF:
        raise CanProtocolError(f"{len(joints)} joints do not fit the default protocol (at most 255)")
    messages = []
    for i, name in enumerate(joints):
        vmax = min(float(velocity_limit[i]), 32.0) if np.isfinite(velocity_limit[i]) else 32.0
        for base, kind in ((COMMAND_BASE_ID, "CMD"), (STATE_BASE_ID, "STATE")):
            messages.append(db.Message(base + i, f"JOINT_{kind}_{name}", 8, _joint_signals(lower[i], upper[i], vmax),
                                       comment=f"{name}: {'command' if kind == 'CMD' else 'measured state'}"))
    messages.append(db.Message(SYNC_ID, SYNC_MESSAGE, 6, [
        db.Signal("step", 0, 32, minimum=0, maximum=2**32 - 1),
        db.Signal("counter", 32, 8, minimum=0, maximum=255),
        db.Signal("joints", 40, 8, minimum=0, maximum=255),
    ], comment="end of a control cycle: apply the commands of this counter"))
    return db.Database(messages)


def robot_database(model):
    """The default database of a robot's actuated joints (the free-flyer excluded)."""
    return default_database(*model.actuated())


def shipped_dbc(robot: str) -> Path:
    """The DBC shipped as package data for a robot, e.g. hqpbench/data/hrp2_standin.dbc."""
    return Path(__file__).resolve().parents[1] / "data" / f"{robot}.dbc"


@dataclass(frozen=True)
class JointSignals:
    command: str  # message name
    state: str | None
    position: str = "position"
    velocity: str | None = "velocity"
    counter: str | None = "counter"


class CommandProtocol:
    """Encodes a control step as frames and decodes frames back, through a DBC database."""

    fd = False  # frames are sent as CAN FD (with bit-rate switching) when True

    def __init__(self, database, joints: list[str], signals: dict[str, JointSignals], sync: str = SYNC_MESSAGE):
        self.db = database
        self.joints = list(joints)
        self.signals = signals
        names = {m.name for m in database.messages}
        for joint in self.joints:
            spec = signals.get(joint)
            if spec is None:
                raise CanConfigError(f"no CAN mapping for joint {joint!r}")
            for message in (spec.command, spec.state):
                if message is not None and message not in names:
                    raise CanConfigError(f"joint {joint!r}: no message {message!r} in the DBC; messages: "
                                         f"{', '.join(sorted(names)[:12])}{' ...' if len(names) > 12 else ''}")
        if sync not in names:
            raise CanConfigError(f"no sync message {sync!r} in the DBC")
        self._command = [database.get_message_by_name(signals[j].command) for j in self.joints]
        self._state = [database.get_message_by_name(signals[j].state) if signals[j].state else None
                       for j in self.joints]
        self._sync = database.get_message_by_name(sync)
        self._check_layout()
        self._by_id = {m.frame_id: m for m in database.messages}
        self._command_index = {m.frame_id: i for i, m in enumerate(self._command)}
        self._state_index = {m.frame_id: i for i, m in enumerate(self._state) if m is not None}

    def _check_layout(self) -> None:
        """One frame per joint and direction, every mapped signal present, the sync apart."""
        for kind, messages in (("command", self._command), ("state", self._state)):
            seen: dict[int, str] = {}
            for joint, message in zip(self.joints, messages):
                if message is None:
                    continue
                if message.frame_id in seen:
                    raise CanConfigError(f"joints {seen[message.frame_id]!r} and {joint!r} share the {kind} frame "
                                         f"{message.name} (id {message.frame_id:#x}); each joint needs its own")
                seen[message.frame_id] = joint
                spec = self.signals[joint]
                for signal in (spec.position, spec.velocity, spec.counter):
                    if signal is not None and signal not in {sig.name for sig in message.signals}:
                        raise CanConfigError(f"joint {joint!r}: message {message.name} has no signal {signal!r}; "
                                             f"signals: {', '.join(sig.name for sig in message.signals)}")
            if self._sync.frame_id in seen:
                raise CanConfigError(f"the sync message {self._sync.name} shares id {self._sync.frame_id:#x} with "
                                     f"joint {seen[self._sync.frame_id]!r}'s {kind} frame")

    def check_commands(self, lower, upper, allow_coarse: bool = False) -> None:
        """Refuse a position signal that cannot carry a joint's range, or (unless ``allow_coarse``)
        whose step is coarser than COARSEST_POSITION_STEP; called before anything is sent."""
        for i, (joint, message) in enumerate(zip(self.joints, self._command)):
            signal = message.get_signal_by_name(self.signals[joint].position)
            step = abs(float(signal.scale))
            if step > COARSEST_POSITION_STEP and not allow_coarse:
                raise CanConfigError(f"joint {joint!r}: position signal {message.name}.{signal.name} steps "
                                     f"{step:g} rad a bit, coarser than {COARSEST_POSITION_STEP:g}; say "
                                     "allow_coarse: true in can: if that is intended")
            raw = (-(2 ** (signal.length - 1)), 2 ** (signal.length - 1) - 1) if signal.is_signed \
                else (0, 2 ** signal.length - 1)
            span = sorted(signal.scale * r + signal.offset for r in raw)
            lo, hi = float(lower[i]), float(upper[i])
            if (np.isfinite(lo) and lo < span[0]) or (np.isfinite(hi) and hi > span[1]):
                raise CanConfigError(f"joint {joint!r}: position signal {message.name}.{signal.name} carries "
                                     f"[{span[0]:g}, {span[1]:g}] rad, the joint moves in [{lo:g}, {hi:g}]")

    def subset(self, joints: list[str]) -> CommandProtocol:
        """The same database and frames for some of the joints (one bus of several)."""
        return CommandProtocol(self.db, list(joints), {j: self.signals[j] for j in joints}, self._sync.name)

    @classmethod
    def default(cls, joints, lower, upper, velocity_limit) -> CommandProtocol:
        db = default_database(joints, lower, upper, velocity_limit)
        return cls(db, list(joints), {j: JointSignals(f"JOINT_CMD_{j}", f"JOINT_STATE_{j}") for j in joints})

    @classmethod
    def from_dbc(cls, path: str | Path, joints, mapping: dict | None = None) -> CommandProtocol:
        """A user's DBC; ``mapping`` joint -> {command, state, position, velocity, counter}."""
        import cantools

        try:
            db = cantools.database.load_file(str(path), strict=True)
        except (OSError, cantools.database.UnsupportedDatabaseFormatError, ValueError, KeyError, IndexError,
                UnicodeDecodeError, RecursionError) as exc:
            first = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
            raise CanConfigError(f"{path}: cannot read the DBC: {first}") from None
        mapping = mapping or {}
        unknown = sorted(set(mapping) - set(joints))
        if unknown:
            raise CanConfigError(f"mapping names {', '.join(map(repr, unknown[:5]))}, not a joint of the robot; "
                                 f"joints: {', '.join(list(joints)[:8])}{' ...' if len(joints) > 8 else ''}")
        signals = {}
        for joint in joints:
            spec = dict(mapping.get(joint, {}))
            spec.setdefault("command", f"JOINT_CMD_{joint}")
            spec.setdefault("state", f"JOINT_STATE_{joint}" if f"JOINT_STATE_{joint}" in
                            {m.name for m in db.messages} else None)
            signals[joint] = JointSignals(**spec)
        return cls(db, list(joints), signals)

    # -- encoding ---------------------------------------------------------------------------
    def _encode(self, message, data: dict, what: str) -> bytes:
        from cantools.database.errors import EncodeError

        try:
            return message.encode(data, strict=True)
        except (EncodeError, KeyError, ValueError) as exc:
            raise CanProtocolError(f"{what}: refused by {message.name}: {exc}") from None

    def encode_step(self, step: int, positions, velocities) -> list[tuple[int, bytes]]:
        """(arbitration id, payload) of every frame of one step, commands then SYNC."""
        counter = step % 256
        frames = []
        for i, message in enumerate(self._command):
            spec = self.signals[self.joints[i]]
            data = {spec.position: float(positions[i])}
            if spec.velocity:
                data[spec.velocity] = float(velocities[i])
            if spec.counter:
                data[spec.counter] = counter
            frames.append((message.frame_id,
                           self._encode(message, data, f"step {step}, joint {self.joints[i]}")))
        frames.append((self._sync.frame_id, self._encode(
            self._sync, {"step": step, "counter": counter, "joints": len(self.joints)}, f"step {step}, sync")))
        return frames

    def encode_state(self, index: int, position: float, velocity: float, counter: int) -> tuple[int, bytes]:
        message = self._state[index]
        spec = self.signals[self.joints[index]]
        data = {spec.position: float(position)}
        if spec.velocity:
            data[spec.velocity] = float(velocity)
        if spec.counter:
            data[spec.counter] = counter
        return message.frame_id, self._encode(message, data, f"state of {self.joints[index]}")

    # -- decoding ---------------------------------------------------------------------------
    def kind(self, frame_id: int) -> str | None:
        if frame_id == self._sync.frame_id:
            return "sync"
        if frame_id in self._command_index:
            return "command"
        if frame_id in self._state_index:
            return "state"
        return None

    def decode_joint(self, frame_id: int, payload: bytes) -> tuple[int, float, float, int | None]:
        """(joint index, position, velocity, counter) of a command or state frame."""
        index = self._command_index.get(frame_id, self._state_index.get(frame_id))
        values = self._by_id[frame_id].decode(payload, decode_choices=False)
        spec = self.signals[self.joints[index]]
        return (index, float(values[spec.position]), float(values.get(spec.velocity, np.nan)) if spec.velocity
                else np.nan, int(values[spec.counter]) if spec.counter else None)

    def decode_frame(self, frame_id: int, payload: bytes) -> list[tuple[int, float, float, int | None]]:
        """Every joint a command or state frame carries: [(index, position, velocity, counter)]."""
        return [self.decode_joint(frame_id, payload)]

    def decode_sync(self, payload: bytes) -> tuple[int, int]:
        values = self._sync.decode(payload)
        return int(values["step"]), int(values["counter"])

    def resolution(self, joint: int) -> tuple[float, float]:
        """Quantisation step (position, velocity) of a joint's command signals."""
        message, spec = self._command[joint], self.signals[self.joints[joint]]
        pos = message.get_signal_by_name(spec.position).scale
        vel = message.get_signal_by_name(spec.velocity).scale if spec.velocity else np.nan
        return float(pos), float(vel)

    def mid_positions(self) -> np.ndarray:
        """A position every command signal accepts: the middle of its range, or 0 (what the bus
        budget encodes to count a cycle's bytes)."""
        values = []
        for i, joint in enumerate(self.joints):
            signal = self._command[i].get_signal_by_name(self.signals[joint].position)
            lo, hi = signal.minimum, signal.maximum
            values.append(0.5 * (lo + hi) if lo is not None and hi is not None else 0.0)
        return np.array(values)
