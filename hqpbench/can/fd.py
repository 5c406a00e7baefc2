"""CAN FD profile: the commands of several joints in one 64-byte frame, and the bus budget.

``profile: dbc`` with ``fd: true`` (and no DBC of one's own) generates this FD DBC::

    JOINTS_CMD_<k>  id 0x100 + k  FD, 64 bytes, bit-rate switching
                    byte 0: counter uint8 (step mod 256)
                    then per joint j of the group (FD_JOINTS_PER_FRAME = 10, 6 bytes each):
                    <j>_position int32 x 1e-6 rad [joint limits], <j>_velocity int16 x 1e-3 rad/s
    SYNC            id 0x080, as in the classic profile
    JOINT_STATE_<j> id 0x200 + i, as in the classic profile (answers stay one frame per joint)

28 joints take 3 command frames and the SYNC: 4 frames a cycle instead of 29 (the bus budget
of both is ``timing.bus_budget``).
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import CanConfigError
from .protocol import (
    COMMAND_BASE_ID,
    CommandProtocol,
    JointSignals,
    _cantools,
    default_database,
)

FD_JOINTS_PER_FRAME = 10  # 1 + 10 x 6 = 61 of 64 bytes
FD_FRAME_BYTES = 64


# Vector's attributes that mark a DBC's bus and frames as CAN FD (what CANdb++, cantools and
# python-can's tools read); StandardCAN_FD is entry 14 of the VFrameFormat enumeration
_FD_ATTRIBUTES = (
    'BA_DEF_  "BusType" STRING ;\n'
    'BA_DEF_ BO_  "VFrameFormat" ENUM  "StandardCAN","ExtendedCAN","reserved","J1939PG","reserved","reserved",'
    '"reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","StandardCAN_FD",'
    '"ExtendedCAN_FD";\n'
    'BA_DEF_DEF_  "BusType" "CAN";\n'
    'BA_DEF_DEF_  "VFrameFormat" "StandardCAN";\n'
    'BA_ "BusType" "CAN FD";\n'
)


def fd_database(joints, lower, upper, velocity_limit, per_frame: int = FD_JOINTS_PER_FRAME):
    """The classic database (states, SYNC) with the commands packed into FD frames; its DBC text
    (``as_dbc_string``) marks the bus and the packed frames as CAN FD."""
    import cantools

    db = _fd_messages(joints, lower, upper, velocity_limit, per_frame)
    text = db.as_dbc_string().replace("\r\n", "\n").rstrip("\n") + "\n\n" + _FD_ATTRIBUTES + "".join(
        f'BA_ "VFrameFormat" BO_ {m.frame_id} 14;\n' for m in db.messages if m.is_fd)
    return cantools.database.load_string(text, database_format="dbc", strict=True)


def _fd_messages(joints, lower, upper, velocity_limit, per_frame: int):
    db, conv = _cantools()
    classic = default_database(joints, lower, upper, velocity_limit)
    keep = [m for m in classic.messages if not m.name.startswith("JOINT_CMD_")]
    messages = []
    for k in range(math.ceil(len(joints) / per_frame)):
        signals = [db.Signal("counter", 0, 8, minimum=0, maximum=255)]
        for i, name in enumerate(joints[k * per_frame:(k + 1) * per_frame]):
            j = k * per_frame + i
            vmax = min(float(velocity_limit[j]), 32.0) if np.isfinite(velocity_limit[j]) else 32.0
            at = 8 + 48 * i
            signals += [
                db.Signal(f"{name}_position", at, 32, is_signed=True, conversion=conv.factory(scale=1e-6),
                          minimum=float(lower[j]) if np.isfinite(lower[j]) else None,
                          maximum=float(upper[j]) if np.isfinite(upper[j]) else None, unit="rad"),
                db.Signal(f"{name}_velocity", at + 32, 16, is_signed=True, conversion=conv.factory(scale=1e-3),
                          minimum=-vmax, maximum=vmax, unit="rad/s"),
            ]
        messages.append(db.Message(COMMAND_BASE_ID + k, f"JOINTS_CMD_{k}", FD_FRAME_BYTES, signals, is_fd=True,
                                   comment=f"commands of joints {k * per_frame} to "
                                           f"{min(len(joints), (k + 1) * per_frame) - 1}"))
    return db.Database(messages + keep)


class PackedProtocol(CommandProtocol):
    """Commands of several joints per frame (CAN FD); states one frame per joint, as classic."""

    fd = True

    def _check_layout(self) -> None:
        seen: dict[tuple[int, str], str] = {}
        for joint, message in zip(self.joints, self._command):
            spec = self.signals[joint]
            names = {sig.name for sig in message.signals}
            for signal in (spec.position, spec.velocity, spec.counter):
                if signal is None:
                    continue
                if signal not in names:
                    raise CanConfigError(f"joint {joint!r}: message {message.name} has no signal {signal!r}")
                if signal != spec.counter and (message.frame_id, signal) in seen:
                    raise CanConfigError(f"joints {seen[(message.frame_id, signal)]!r} and {joint!r} share signal "
                                         f"{message.name}.{signal}")
                seen[(message.frame_id, signal)] = joint
        if self._sync.frame_id in {m.frame_id for m in self._command}:
            raise CanConfigError(f"the sync message shares id {self._sync.frame_id:#x} with a command frame")
        self._groups: dict[int, list[int]] = {}
        for i, message in enumerate(self._command):
            self._groups.setdefault(message.frame_id, []).append(i)

    @classmethod
    def default(cls, joints, lower, upper, velocity_limit, per_frame: int = FD_JOINTS_PER_FRAME) -> PackedProtocol:
        joints = list(joints)
        db = fd_database(joints, lower, upper, velocity_limit, per_frame)
        signals = {j: JointSignals(f"JOINTS_CMD_{i // per_frame}", f"JOINT_STATE_{j}", f"{j}_position",
                                   f"{j}_velocity", "counter") for i, j in enumerate(joints)}
        return cls(db, joints, signals)

    def encode_step(self, step: int, positions, velocities) -> list[tuple[int, bytes]]:
        counter = step % 256
        frames = []
        for frame_id, members in self._groups.items():
            message = self._command[members[0]]
            data = {"counter": counter}
            for i in members:
                spec = self.signals[self.joints[i]]
                data[spec.position] = float(positions[i])
                if spec.velocity:
                    data[spec.velocity] = float(velocities[i])
            frames.append((frame_id, self._encode(message, data, f"step {step}, joints of {message.name}")))
        frames.append((self._sync.frame_id, self._encode(
            self._sync, {"step": step, "counter": counter, "joints": len(self.joints)}, f"step {step}, sync")))
        return frames

    def decode_frame(self, frame_id: int, payload: bytes) -> list[tuple[int, float, float, int | None]]:
        if frame_id not in self._groups:
            return super().decode_frame(frame_id, payload)
        values = self._by_id[frame_id].decode(payload, decode_choices=False)
        out = []
        for i in self._groups[frame_id]:
            spec = self.signals[self.joints[i]]
            out.append((i, float(values[spec.position]), float(values[spec.velocity]) if spec.velocity else np.nan,
                        int(values[spec.counter]) if spec.counter else None))
        return out

    # joint states keep the classic layout (signals position, velocity, counter of their own frame)
    def encode_state(self, index: int, position: float, velocity: float, counter: int) -> tuple[int, bytes]:
        message = self._state[index]
        return message.frame_id, self._encode(message, {"position": float(position), "velocity": float(velocity),
                                                        "counter": counter}, f"state of {self.joints[index]}")

    def decode_joint(self, frame_id: int, payload: bytes) -> tuple[int, float, float, int | None]:
        if frame_id in self._groups:
            raise ValueError(f"frame {frame_id:#x} carries several joints: use decode_frame")
        index = self._state_index[frame_id]
        values = self._by_id[frame_id].decode(payload, decode_choices=False)
        return index, float(values["position"]), float(values["velocity"]), int(values["counter"])

    def kind(self, frame_id: int) -> str | None:
        if frame_id in self._groups:
            return "command"
        return super().kind(frame_id)
