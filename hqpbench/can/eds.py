"""The EDS (CiA 306 electronic data sheet) of the CiA 402 drives hqpbench drives and emulates.

One file per robot: the object dictionary of a servo drive in cyclic synchronous position
mode (the objects below), with the robot's defaults — the encoder resolution (0x608F), the
heartbeat time (0x1017), the PDO mappings — and, in its comments, the joint table: node id,
counts per radian, direction and offset of every joint. A bench engineer loads it in any
CANopen tool; ``hqpbench`` loads it with the ``canopen`` package on both sides.

    0x6040 controlword U16 rw (RPDO)    0x6041 statusword U16 ro (TPDO)
    0x6060 modes of operation I8 rw     0x6061 modes of operation display I8 ro
    0x607A target position I32 rw       0x6064 position actual value I32 ro
    0x60B1 velocity offset I32 rw       0x60C2 interpolation period: sub1 value U8, sub2 index I8
    0x608F position encoder resolution: sub1 increments U32, sub2 motor revolutions U32
    RPDO1 (0x1400/0x1600): COB-ID 0x200 + node, on SYNC: target position
    TPDO1 (0x1800/0x1A00): COB-ID 0x180 + node, every SYNC: statusword, position actual value
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass

from .cia402_objects import (
    CONTROLWORD,
    DEVICE_TYPE,
    ENCODER_RESOLUTION,
    ERROR_REGISTER,
    IDENTITY,
    INTERPOLATION_PERIOD,
    MODES_OF_OPERATION,
    MODES_OF_OPERATION_DISPLAY,
    POSITION_ACTUAL,
    PRODUCER_HEARTBEAT,
    REQUIRED,
    RPDO1_BASE,
    RPDO1_COMMUNICATION,
    RPDO1_MAPPING,
    SERVO_DRIVE_TYPE,
    STATUSWORD,
    TARGET_POSITION,
    TPDO1_BASE,
    TPDO1_COMMUNICATION,
    TPDO1_MAPPING,
    VELOCITY_OFFSET,
)

COUNTS_PER_REVOLUTION = 2**19  # a 19-bit single-turn encoder, common on servo drives
COUNTS_PER_RADIAN = COUNTS_PER_REVOLUTION / (2 * math.pi)  # 83443.0: 1.2e-5 rad a count
HEARTBEAT_MS = 100  # producer heartbeat of each drive; the consumer allows 3 periods of silence


@dataclass(frozen=True)
class JointDrive:
    """How a joint's radians become a drive's increments: counts = direction * counts_per_rad * (q - offset)."""

    joint: str
    node_id: int
    counts_per_rad: float = COUNTS_PER_RADIAN
    direction: int = 1
    offset: float = 0.0  # [rad] joint angle at increment 0

    def counts(self, q: float) -> int:
        return int(round(self.direction * self.counts_per_rad * (q - self.offset)))

    def counts_per_second(self, qdot: float) -> int:
        """A joint velocity [rad/s] in increments per second (0x60B1 velocity offset)."""
        return int(round(self.direction * self.counts_per_rad * qdot))

    def radians(self, counts: int) -> float:
        return counts / (self.direction * self.counts_per_rad) + self.offset


def default_drives(joints) -> list[JointDrive]:
    if len(joints) > 127:
        raise ValueError(f"{len(joints)} joints; CANopen node ids go up to 127")
    return [JointDrive(j, i + 1) for i, j in enumerate(joints)]


def _var(index: int, name: str, data_type: int, access: str, default, pdo: bool = False, sub: int | None = None):
    section = f"{index:04X}" if sub is None else f"{index:04X}sub{sub:X}"
    return [f"[{section}]", f"ParameterName={name}", "ObjectType=0x7", f"DataType=0x{data_type:04X}",
            f"AccessType={access}", f"DefaultValue={default}", f"PDOMapping={int(pdo)}", ""]


def _record(index: int, name: str, members: list[tuple[str, int, str, object]]):
    lines = [f"[{index:04X}]", f"ParameterName={name}", "ObjectType=0x9", f"SubNumber={len(members) + 1}", ""]
    lines += _var(index, "Highest sub-index supported", 0x0005, "ro", len(members), sub=0)
    for sub, (member, data_type, access, default) in enumerate(members, start=1):
        lines += _var(index, member, data_type, access, default, sub=sub)
    return lines


U8, U16, U32, I8, I32 = 0x0005, 0x0006, 0x0007, 0x0002, 0x0004  # CiA 301 data types


def _mapped(index: int, bits: int) -> str:
    """A PDO mapping entry: index, sub-index 0, length in bits (CiA 301)."""
    return f"0x{index:04X}00{bits:02X}"


def eds_text(robot: str, drives: list[JointDrive], dt: float, velocity_offset: bool = False,
             heartbeat_ms: int = HEARTBEAT_MS, file_name: str | None = None) -> str:
    """The EDS of the robot's drives; ``dt`` [s] is the default interpolation period (0x60C2);
    ``velocity_offset`` maps 0x60B1 after the target in RPDO1 (the master then sends qdot too);
    ``heartbeat_ms`` is the producer heartbeat time 0x1017, which the master configures and
    supervises (3 periods of silence stop the stream)."""
    if not 1 <= int(heartbeat_ms) <= 65535:
        raise ValueError(f"heartbeat {heartbeat_ms} ms does not fit 0x1017 (1 to 65535 ms)")
    exponent = -3 if dt >= 1e-3 else -6
    value = int(round(dt / 10**exponent))
    if not 0 < value <= 255:
        raise ValueError(f"interpolation period {dt} s does not fit 0x60C2 (value <= 255 x 10^{exponent} s)")
    name = file_name or f"{robot}.eds"
    lines = ["[FileInfo]", f"FileName={name}", "FileVersion=1", "FileRevision=0", "EDSVersion=4.0",
             f"Description=CiA 402 drives of {robot} in cyclic synchronous position mode (hqpbench)",
             "CreatedBy=hqpbench", "", "[DeviceInfo]", "VendorName=hqpbench", "ProductName=hqpbench CSP drive",
             "BaudRate_1000=1", "SimpleBootUpSlave=1", "Granularity=8", "NrOfRXPDO=1", "NrOfTXPDO=1",
             "LSS_Supported=0", "", "[Comments]"]
    table = [f"joint {d.joint}: node {d.node_id}, {d.counts_per_rad:.6g} counts/rad, direction {d.direction:+d}, "
             f"offset {d.offset:g} rad" for d in drives]
    lines += [f"Lines={len(table)}"] + [f"Line{i + 1}={text}" for i, text in enumerate(table)] + [""]
    mandatory = [DEVICE_TYPE, ERROR_REGISTER, IDENTITY]
    optional = [PRODUCER_HEARTBEAT, RPDO1_COMMUNICATION, RPDO1_MAPPING, TPDO1_COMMUNICATION, TPDO1_MAPPING]
    manufacturer = [CONTROLWORD, STATUSWORD, MODES_OF_OPERATION, MODES_OF_OPERATION_DISPLAY, TARGET_POSITION,
                    POSITION_ACTUAL, ENCODER_RESOLUTION, VELOCITY_OFFSET, INTERPOLATION_PERIOD]
    for title, indices in (("MandatoryObjects", mandatory), ("OptionalObjects", optional),
                           ("ManufacturerObjects", manufacturer)):
        lines += [f"[{title}]", f"SupportedObjects={len(indices)}"]
        lines += [f"{i + 1}=0x{index:04X}" for i, index in enumerate(indices)] + [""]
    lines += _var(DEVICE_TYPE, "Device type", U32, "ro", f"{SERVO_DRIVE_TYPE:#010x}")
    lines += _var(ERROR_REGISTER, "Error register", U8, "ro", 0)
    lines += _record(IDENTITY, "Identity object", [("Vendor-ID", U32, "ro", 0), ("Product code", U32, "ro", 402),
                                                  ("Revision number", U32, "ro", 1), ("Serial number", U32, "ro", 0)])
    lines += _var(PRODUCER_HEARTBEAT, "Producer heartbeat time", U16, "rw", int(heartbeat_ms))
    lines += _record(RPDO1_COMMUNICATION, "RPDO1 communication parameter", [("COB-ID used by RPDO", U32, "rw",
                                                                            f"$NODEID+{RPDO1_BASE:#x}"),
                                                               ("Transmission type", U8, "rw", 1)])
    rpdo = [("Mapped object 1", U32, "rw", _mapped(TARGET_POSITION, 32))]
    if velocity_offset:
        rpdo.append(("Mapped object 2", U32, "rw", _mapped(VELOCITY_OFFSET, 32)))
    lines += _record(RPDO1_MAPPING, "RPDO1 mapping parameter", rpdo)
    lines += _record(TPDO1_COMMUNICATION, "TPDO1 communication parameter", [("COB-ID used by TPDO", U32, "rw",
                                                                            f"$NODEID+{TPDO1_BASE:#x}"),
                                                               ("Transmission type", U8, "rw", 1)])
    lines += _record(TPDO1_MAPPING, "TPDO1 mapping parameter", [("Mapped object 1", U32, "rw", _mapped(STATUSWORD, 16)),
                                                               ("Mapped object 2", U32, "rw",
                                                                _mapped(POSITION_ACTUAL, 32))])
    lines += _var(CONTROLWORD, "Controlword", U16, "rw", 0, pdo=True)
    lines += _var(STATUSWORD, "Statusword", U16, "ro", 0, pdo=True)
    lines += _var(MODES_OF_OPERATION, "Modes of operation", I8, "rw", 0, pdo=True)
    lines += _var(MODES_OF_OPERATION_DISPLAY, "Modes of operation display", I8, "ro", 0, pdo=True)
    lines += _var(TARGET_POSITION, "Target position", I32, "rw", 0, pdo=True)
    lines += _var(POSITION_ACTUAL, "Position actual value", I32, "ro", 0, pdo=True)
    lines += _record(ENCODER_RESOLUTION, "Position encoder resolution",
                     [("Encoder increments", U32, "rw", COUNTS_PER_REVOLUTION), ("Motor revolutions", U32, "rw", 1)])
    lines += _var(VELOCITY_OFFSET, "Velocity offset", I32, "rw", 0, pdo=True)
    lines += _record(INTERPOLATION_PERIOD, "Interpolation time period",
                     [("Interpolation time period value", U8, "rw", value),
                      ("Interpolation time index", I8, "rw", exponent)])
    return "\n".join(lines) + "\n"


def maps_velocity_offset(eds) -> bool:
    """Whether RPDO1's mapping (0x1600) carries the velocity offset 0x60B1; ``eds`` is an EDS
    file, or an object dictionary already read from one (a node's, for the master)."""
    od = read_eds(eds) if isinstance(eds, (str, os.PathLike)) else eds
    if RPDO1_MAPPING not in od:
        return False
    record = od[RPDO1_MAPPING]
    return any(sub and (int(record[sub].default or 0) >> 16) == VELOCITY_OFFSET for sub in record.subindices)


def read_eds(eds: str):
    """The object dictionary of an EDS file, or one CanConfigError naming the file."""
    import canopen

    from ..exceptions import CanConfigError

    quiet = logging.getLogger("canopen.objectdictionary.eds")  # its warnings would come before our one line
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        od = canopen.import_od(eds, 1)
    except Exception as exc:  # noqa: BLE001 - configparser, OSError, ValueError...: one line for all
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CanConfigError(f"{eds}: not an EDS file canopen can read ({first})") from None
    finally:
        quiet.setLevel(level)
    for index in REQUIRED:
        if index not in od:
            raise CanConfigError(f"{eds}: no object {index:#06x}; a CiA 402 CSP drive needs 0x6040, 0x6041, "
                                 "0x607A and 0x6064 (hqpbench eds writes one)")
    return od
