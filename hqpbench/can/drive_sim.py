"""Emulated CiA 402 drives: one ``canopen`` LocalNode per joint, its object dictionary from the EDS.

Each node answers SDO, follows NMT, produces its heartbeat (0x1017), walks the CiA 402 state
machine as the controlword commands (switch on disabled -> ready to switch on -> switched on ->
operation enabled; a fault on demand), and in cyclic synchronous position mode follows its
target: at every SYNC the position actual value moves towards the last RPDO's target by at most
``max_step`` increments (a rate-limited drive), then TPDO1 (statusword, position actual) goes
out. Statistics as the classic emulator's: cycles, RPDOs missing at a SYNC, late SYNCs.

``fault=(node_id, sync_count, kind)`` injects a failure: "fault" (statusword fault bit and an
EMCY 0x5530) or "heartbeat" (the node falls silent), to test the master's error path.
"""

from __future__ import annotations

import struct
import threading
import time
from dataclasses import dataclass, field

from .cia402 import CanopenPeer
from .cia402_objects import (
    COMMAND_MASK,
    CONTROLWORD,
    EMCY_DEVICE_HARDWARE,
    ENABLE_OPERATION,
    ENABLED_WORD,
    FAULT_BIT,
    FAULT_RESET,
    FAULT_WORD,
    MODES_OF_OPERATION,
    MODES_OF_OPERATION_DISPLAY,
    POSITION_ACTUAL,
    PRODUCER_HEARTBEAT,
    READY_WORD,
    RPDO1_BASE,
    SHUTDOWN,
    STATUSWORD,
    SWITCH_ON,
    SWITCH_ON_DISABLED_WORD,
    SWITCHED_ON_WORD,
    SYNC_COB,
    VELOCITY_OFFSET,
)
from .drive_model import Drives

_TPDO = struct.Struct("<Hi")
TRANSITIONS = {  # (state, controlword command) -> state
    (SWITCH_ON_DISABLED_WORD, SHUTDOWN): READY_WORD,
    (READY_WORD, SWITCH_ON): SWITCHED_ON_WORD,
    (SWITCHED_ON_WORD, ENABLE_OPERATION): ENABLED_WORD,
    (READY_WORD, ENABLE_OPERATION): ENABLED_WORD,
    (ENABLED_WORD, SWITCH_ON): SWITCHED_ON_WORD,
    (ENABLED_WORD, SHUTDOWN): READY_WORD,
    (SWITCHED_ON_WORD, SHUTDOWN): READY_WORD,
}


@dataclass
class DriveSimStats:
    cycles: int = 0
    rpdos: int = 0
    missing: int = 0  # RPDOs a SYNC found absent (node in operation, no new target since the last SYNC)
    late: int = 0  # SYNCs more than 1.5 periods after the previous one
    intervals: list[float] = field(default_factory=list)

    def summary(self) -> dict:
        return {"cycles": self.cycles, "rpdos": self.rpdos, "missing_rpdos": self.missing, "late_syncs": self.late}


class _Drive:
    def __init__(self, node, max_step: int):
        self.node, self.max_step = node, max_step
        self.state = SWITCH_ON_DISABLED_WORD
        self.target = self.actual = self.velocity_offset = 0
        self.fresh = False
        self._publish()
        node.add_write_callback(self._on_write)

    def _publish(self) -> None:
        self.node.data_store.setdefault(STATUSWORD, {})[0] = struct.pack("<H", self.state)
        self.node.data_store.setdefault(POSITION_ACTUAL, {})[0] = struct.pack("<i", self.actual)

    def _on_write(self, index, subindex, od, data) -> None:
        if index == CONTROLWORD:
            command = struct.unpack("<H", data)[0] & COMMAND_MASK
            if self.state == FAULT_WORD and command & FAULT_RESET:
                self.state = SWITCH_ON_DISABLED_WORD  # fault reset
            else:
                self.state = TRANSITIONS.get((self.state, command), self.state)
            self._publish()
        elif index == MODES_OF_OPERATION:
            self.node.data_store.setdefault(MODES_OF_OPERATION_DISPLAY, {})[0] = bytes(data)

    def follow(self) -> None:
        if self.state == ENABLED_WORD:
            delta = max(-self.max_step, min(self.max_step, self.target - self.actual))
            self.actual += delta
        self._publish()


class DriveEmulator(CanopenPeer):
    """The drives of ``drives`` on ``bus`` until ``close`` (which shuts the bus down when owned)."""

    def __init__(self, bus, drives, eds: str, dt: float, max_speed: float = 10.0, fault: tuple | None = None,
                 owns_bus: bool = True, models=None, seed: int = 0):
        """``models``: a drive model per drive (``drive_model``) instead of the rate limit of
        ``max_speed`` [rad/s]; stepped at every SYNC in radians, reported in increments."""
        import canopen

        super().__init__(bus, owns_bus)
        self.dt, self.fault = dt, fault
        self._joint_drives = {d.node_id: d for d in drives}
        self._models, self._seed = (list(models) if models is not None else None), seed
        self._model_state: Drives | None = None
        self.stats = DriveSimStats()
        self._lock = threading.Lock()
        self._last_sync: float | None = None
        self.drives: dict[int, _Drive] = {}
        for d in drives:
            node = canopen.LocalNode(d.node_id, canopen.import_od(eds, d.node_id))
            self.network.add_node(node)
            node.tpdo.read(from_od=True)
            max_step = max(1, int(max_speed * d.counts_per_rad * dt))  # [increments per SYNC]
            self.drives[d.node_id] = _Drive(node, max_step)
            self.drives[d.node_id].tpdo_cob = node.tpdo[1].cob_id
            self.network.subscribe(RPDO1_BASE + d.node_id, self._on_rpdo)
            node.nmt.start_heartbeat(int(node.sdo[PRODUCER_HEARTBEAT].raw))
        self.network.subscribe(SYNC_COB, self._on_sync)

    def _on_rpdo(self, can_id, data, timestamp) -> None:
        drive = self.drives[can_id - RPDO1_BASE]
        if drive.node.nmt.state == "OPERATIONAL" and len(data) >= 4:
            drive.target = struct.unpack_from("<i", data)[0]
            if len(data) >= 8:  # RPDO1 maps the velocity offset 0x60B1 after the target
                drive.velocity_offset = struct.unpack_from("<i", data, 4)[0]
                drive.node.data_store.setdefault(VELOCITY_OFFSET, {})[0] = bytes(data[4:8])
            drive.fresh = True
            self.stats.rpdos += 1

    def _on_sync(self, can_id, data, timestamp) -> None:
        now = time.perf_counter()
        with self._lock:
            s = self.stats
            if self._last_sync is not None and now - self._last_sync > 1.5 * self.dt:
                s.late += 1
            self._last_sync = now
            s.cycles += 1
            cycle = s.cycles
        if self._models is not None:
            self._step_models()
        for node_id, drive in self.drives.items():
            if self.fault is not None and self.fault[0] == node_id and cycle >= self.fault[1]:
                if self.fault[2] == "heartbeat":
                    drive.node.nmt.stop_heartbeat()
                    continue
                if drive.state != FAULT_WORD:
                    drive.state = FAULT_WORD
                    drive.node.emcy.send(EMCY_DEVICE_HARDWARE, 0x01)  # any code would do
            if drive.node.nmt.state != "OPERATIONAL":
                continue
            if drive.state == ENABLED_WORD and not drive.fresh:
                self.stats.missing += 1
            drive.fresh = False
            if self._models is None:
                drive.follow()
            # TPDO1 maps the statusword (U16) and the position actual value (I32), little endian
            self.network.send_message(drive.tpdo_cob, _TPDO.pack(drive.state | (FAULT_BIT if drive.state == FAULT_WORD
                                                                               else 0), drive.actual))

    def _step_models(self) -> None:
        """Every enabled drive's actual position from its model, the targets in radians."""
        ids = list(self.drives)
        targets = [self._joint_drives[i].radians(self.drives[i].target) for i in ids]
        if self._model_state is None:  # the drives start where their first targets are
            self._model_state = Drives(self._models, targets, self._seed)
        measured = self._model_state.step(targets, self.dt)
        for i, q in zip(ids, measured):
            if self.drives[i].state == ENABLED_WORD:
                self.drives[i].actual = self._joint_drives[i].counts(float(q))
                self.drives[i]._publish()

    def _leave(self) -> None:
        # python-can's cyclic task only sets a flag when stopped: a send already past its check
        # would meet the shut bus and log a traceback, so each task's thread is joined first
        # (canopen keeps the task in NmtSlave._send_task; getattr: no guarantee it stays so)
        tasks = [getattr(drive.node.nmt, "_send_task", None) for drive in self.drives.values()]
        for drive in self.drives.values():
            drive.node.nmt.stop_heartbeat()
        for task in tasks:
            thread = getattr(task, "thread", None)
            if thread is not None and thread is not threading.current_thread():
                thread.join(timeout=1.0)
