"""CANopen CiA 402 in cyclic synchronous position mode: the master side, on the ``canopen`` package.

Start-up, as a master does it, node by node: NMT pre-operational; by SDO the mode of operation
(0x6060 = 8, CSP), the interpolation period (0x60C2 = dt), the heartbeat (0x1017) and the PDOs
(RPDO1: target position 0x607A, on SYNC; TPDO1: statusword 0x6041 and position actual 0x6064,
every SYNC), saved with canopen's PDO maps; NMT operational; then the CiA 402 state machine
walked through the controlword (shutdown 0x06, switch on 0x07, enable operation 0x0F) until
the statusword says "operation enabled", each transition with a timeout and an error naming
the node, the joint and the state it is stuck in.

Each control step: one RPDO per joint with its target in increments (``eds.JointDrive``), then
one SYNC. The drives answer every SYNC with a TPDO; the master records SYNC-to-last-TPDO
latency, and stops the stream (``DriveError``, exit 5) when a drive reports a fault (statusword
bit 3, or an EMCY) or it falls silent, neither heartbeat nor TPDO, for HEARTBEAT_LOSS heartbeat periods
(every drive at once: a stalled bus, after ALL_SILENT_S).
"""

from __future__ import annotations

import collections
import logging
import struct
import threading
import time

import numpy as np

from ..exceptions import (
    CanBusError,
    DriveError,  # noqa: F401 - raised here, defined with the others
)
from .cia402_objects import (
    CONTROLWORD,
    CSP_MODE,
    ENABLE_OPERATION,
    FAULT_BIT,
    INTERPOLATION_PERIOD,
    MODES_OF_OPERATION,
    MODES_OF_OPERATION_DISPLAY,
    POSITION_ACTUAL,
    PRODUCER_HEARTBEAT,
    SHUTDOWN,
    STATUSWORD,
    SWITCH_ON,
    TARGET_POSITION,
    VELOCITY_OFFSET,
    state_of,
)
from .eds import HEARTBEAT_MS, JointDrive, maps_velocity_offset
from .stats import StreamStats

log = logging.getLogger(__name__)
_TARGET = struct.Struct("<i")
_TARGET_AND_VELOCITY = struct.Struct("<ii")
HEARTBEAT_LOSS = 3  # heartbeat periods of silence that count as a lost drive
# [s] when every drive is silent at once, the bus or the process sending for them stalled (a
# loaded machine deschedules a software bus for hundreds of ms): lost only after this long
ALL_SILENT_S = 2.0
STATE_TIMEOUT = 1.0  # [s] for one state-machine transition
WALK = ((SHUTDOWN, "ready to switch on"), (SWITCH_ON, "switched on"), (ENABLE_OPERATION, "operation enabled"))
RPDO_BYTES, TPDO_BYTES, SYNC_BYTES = 4, 6, 0  # target 0x607A; statusword 0x6041 + position 0x6064; SYNC


def cycle_frames(drives: int, rpdo_bytes: int = RPDO_BYTES) -> list[tuple[int, bool]]:
    """(payload bytes, fd) of one CSP cycle: an RPDO per drive, the SYNC, a TPDO per drive."""
    return [(rpdo_bytes, False)] * drives + [(SYNC_BYTES, False)] + [(TPDO_BYTES, False)] * drives


class CanopenPeer:
    """A canopen Network listening on a python-can bus: the master's side and the emulated
    drives' side alike. ``close`` stops the listener and shuts the bus down when owned."""

    def __init__(self, bus, owns_bus: bool = True):
        import can
        import canopen

        self.bus, self.owns_bus = bus, owns_bus
        self.network = canopen.Network(bus)
        self.network.notifier = can.Notifier(bus, self.network.listeners, 0.1)

    def _leave(self) -> None:
        """What a side says before it goes (NMT, heartbeats)."""

    def close(self) -> None:
        self._leave()
        if self.network.notifier is not None:
            self.network.notifier.stop(1.0)
            self.network.notifier = None
        if self.owns_bus and self.bus is not None:
            self.bus.shutdown()
            self.bus = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _heartbeat_of(node) -> int:
    """[ms] the producer heartbeat time of a node's object dictionary (0x1017), else the default."""
    try:
        value = int(node.object_dictionary[PRODUCER_HEARTBEAT].default or 0)
    except (KeyError, TypeError, ValueError):
        value = 0
    return value if value > 0 else HEARTBEAT_MS


class Cia402Master(CanopenPeer):
    """Drives one CiA 402 node per joint over ``bus`` (``close`` shuts the bus down when owned)."""

    def __init__(self, bus, drives: list[JointDrive], eds: str, dt: float, owns_bus: bool = True,
                 state_timeout: float = STATE_TIMEOUT):
        super().__init__(bus, owns_bus)
        self.drives, self.dt = drives, dt
        self.state_timeout = state_timeout
        self.nodes = [self.network.add_node(d.node_id, eds) for d in drives]
        # the producer heartbeat time each drive is given and supervised with: the EDS's 0x1017
        self.heartbeat_ms = {d.node_id: _heartbeat_of(node) for d, node in zip(drives, self.nodes)}
        self.stats = StreamStats(expected_replies=len(drives))  # every drive answers every SYNC
        self._lock = threading.Lock()
        # a cycle is answered once every drive has sent as many TPDOs as SYNCs up to it: counted so,
        # a TPDO that arrives after the next SYNC is late (its latency says so), not lost
        self._tpdos = {d.node_id: 0 for d in drives}
        self._given_up = -1  # the newest step measured() has returned: a TPDO answering it or older is late
        self.late_answers = np.zeros(len(drives), dtype=int)  # per drive, TPDOs after their cycle's wait
        self._unanswered: collections.deque[float] = collections.deque()  # send times of those SYNCs
        self._answered = 0  # cycles every drive has answered
        self._problem: str | None = None
        self._heartbeat = {d.node_id: time.monotonic() for d in drives}
        self.position = np.zeros(len(drives))  # [rad] the drives' position actual values
        self._index = {d.node_id: i for i, d in enumerate(drives)}
        self._rpdo_cob: list[int] = []  # RPDO1 COB-ID of every node, as its saved map says
        self.velocity_offset: list[bool] = []  # whether a node's RPDO1 maps 0x60B1 after the target

    # -- start-up ------------------------------------------------------------------------------
    def start(self) -> None:
        import canopen

        for drive, node in zip(self.drives, self.nodes):
            where = f"node {drive.node_id} (joint {drive.joint})"
            try:
                node.nmt.state = "PRE-OPERATIONAL"
                node.sdo[MODES_OF_OPERATION].raw = CSP_MODE
                exponent = -3 if self.dt >= 1e-3 else -6
                node.sdo[INTERPOLATION_PERIOD][1].raw = int(round(self.dt / 10**exponent))
                node.sdo[INTERPOLATION_PERIOD][2].raw = exponent
                node.sdo[PRODUCER_HEARTBEAT].raw = self.heartbeat_ms[drive.node_id]
                node.rpdo.read(from_od=True)
                offset = maps_velocity_offset(node.object_dictionary)  # the EDS's own RPDO1 map says
                node.rpdo[1].clear()
                node.rpdo[1].add_variable(TARGET_POSITION)
                if offset:
                    node.rpdo[1].add_variable(VELOCITY_OFFSET)
                node.rpdo[1].trans_type = 1
                node.rpdo[1].enabled = True
                node.tpdo.read(from_od=True)
                node.tpdo[1].clear()
                node.tpdo[1].add_variable(STATUSWORD)
                node.tpdo[1].add_variable(POSITION_ACTUAL)
                node.tpdo[1].trans_type = 1
                node.tpdo[1].enabled = True
                node.rpdo.save()
                node.tpdo.save()
                if node.sdo[MODES_OF_OPERATION_DISPLAY].raw != CSP_MODE:
                    raise DriveError(f"{where}: mode of operation display {node.sdo[MODES_OF_OPERATION_DISPLAY].raw}, "
                                     f"not {CSP_MODE} (CSP)")
                node.nmt.state = "OPERATIONAL"
                for command, wanted in WALK:
                    node.sdo[CONTROLWORD].raw = command
                    self._wait_state(node, drive, wanted)
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
                raise DriveError(f"{where}: no answer to the start-up SDO ({exc})") from None
            self._rpdo_cob.append(node.rpdo[1].cob_id)
            self.velocity_offset.append(offset)
            node.tpdo[1].add_callback(self._on_tpdo)
            node.nmt.add_heartbeat_callback(lambda state, nid=drive.node_id: self._on_heartbeat(nid))
            node.emcy.add_callback(lambda entry, d=drive: self._fault(d, f"EMCY {entry.code:#06x}"))
            self._heartbeat[drive.node_id] = time.monotonic()
        log.info("%d CiA 402 drives in operation enabled, CSP", len(self.nodes))

    def _wait_state(self, node, drive: JointDrive, wanted: str) -> None:
        deadline = time.monotonic() + self.state_timeout
        state = "no statusword"
        while time.monotonic() < deadline:
            state = state_of(node.sdo[STATUSWORD].raw)
            if state == wanted:
                return
            time.sleep(0.002)
        raise DriveError(f"node {drive.node_id} (joint {drive.joint}): stuck in {state!r}, waiting for "
                         f"{wanted!r} after {self.state_timeout:g} s")

    # -- answers ---------------------------------------------------------------------------------
    def _on_heartbeat(self, node_id: int) -> None:
        self._heartbeat[node_id] = time.monotonic()

    def _fault(self, drive: JointDrive, what: str) -> None:
        with self._lock:
            if self._problem is None:
                self._problem = f"node {drive.node_id} (joint {drive.joint}): {what}"

    def _on_tpdo(self, pdo) -> None:
        node_id = pdo.pdo_node.node.id
        # a drive answering the SYNCs is alive: its TPDO counts as a life sign beside its
        # heartbeat (an emulator's heartbeat threads can be starved while its TPDOs flow)
        self._heartbeat[node_id] = time.monotonic()
        index = self._index[node_id]
        statusword = pdo["Statusword"].raw
        self.position[index] = self.drives[index].radians(pdo["Position actual value"].raw)
        if statusword & FAULT_BIT:
            self._fault(self.drives[index], f"statusword {statusword:#06x} ({state_of(statusword)})")
        now = time.perf_counter()
        with self._lock:
            if self._tpdos[node_id] <= self._given_up:  # this TPDO answers a cycle the loop left behind
                self.late_answers[index] += 1
            self._tpdos[node_id] += 1
            while self._unanswered and self._answered < min(self._tpdos.values()):
                self.stats.latency.append(now - self._unanswered.popleft())
                self.stats.replies[self._answered] = len(self.drives)
                self._answered += 1

    def check(self) -> None:
        """Raise DriveError if a drive faulted or its heartbeat stopped."""
        if self._problem is not None:
            raise DriveError(self._problem)
        now = time.monotonic()
        freshest = min(now - t for t in self._heartbeat.values()) if self._heartbeat else 0.0
        for drive in self.drives:
            period = self.heartbeat_ms[drive.node_id]
            silent = now - self._heartbeat[drive.node_id]
            # one drive silent while another was heard within a period: that drive is lost;
            # all silent together: a stalled bus, lost only once ALL_SILENT_S has passed too
            others_alive = freshest < period / 1000.0 and len(self.drives) > 1
            limit = HEARTBEAT_LOSS * period / 1000.0 if others_alive else max(HEARTBEAT_LOSS * period / 1000.0,
                                                                              ALL_SILENT_S)
            if silent > limit:
                raise DriveError(f"node {drive.node_id} (joint {drive.joint}): no heartbeat for {silent:.2f} s "
                                 f"(producer time {period} ms)")

    # -- streaming -------------------------------------------------------------------------------
    def send_step(self, step: int, positions, velocities=None, pacer=None) -> None:
        """One RPDO per joint with its target [increments] (and velocity offset [increments/s]
        where the drive maps 0x60B1), then the SYNC, at the pacer's deadline."""
        lateness = pacer.wait(step) if pacer is not None else None
        if lateness is not None:
            self.stats.jitter.append(lateness)
        self.check()
        import can

        t0 = time.perf_counter()
        try:
            # RPDO1 maps 0x607A (INTEGER32, 4 bytes LE), then 0x60B1 where mapped: packed here rather
            # than through PdoMap's per-variable encoding, which cost 40 % of a cycle (same bytes; tested)
            send = self.network.send_message
            if velocities is None:
                velocities = np.zeros(len(self.drives))
            for cob, drive, q, v, offset in zip(self._rpdo_cob, self.drives, positions, velocities,
                                                self.velocity_offset):
                if offset:
                    send(cob, _TARGET_AND_VELOCITY.pack(drive.counts(float(q)), drive.counts_per_second(float(v))))
                else:
                    send(cob, _TARGET.pack(drive.counts(float(q))))
            with self._lock:
                self._unanswered.append(time.perf_counter())
            self.network.sync.transmit()
        except can.CanError as exc:
            raise CanBusError(f"CAN bus error at step {step}: {exc}") from None
        self.stats.busy.append(time.perf_counter() - t0)
        self.stats.frames += len(self.nodes) + 1
        self.stats.cycles += 1

    def replay(self, trajectory, speed: float | None = 1.0, cycles: int | None = None, period: float | None = None):
        from .streamer import replay_steps

        return replay_steps(self, trajectory, speed, cycles, period)

    def measured(self, step: int, timeout: float) -> np.ndarray:
        """The position actual values the drives answered cycle ``step`` with [rad], waiting at
        most ``timeout`` [s]; nan for a drive that has not answered it (closed loop)."""
        deadline = time.perf_counter() + timeout
        while time.perf_counter() < deadline:
            with self._lock:
                if min(self._tpdos.values()) > step:
                    break
            time.sleep(0.0002)
        with self._lock:
            out = self.position.copy()
            self._given_up = max(self._given_up, step)
            for node_id, count in self._tpdos.items():
                if count <= step:
                    out[self._index[node_id]] = np.nan
        return out

    def wait_for_answers(self, timeout: float = 2.0) -> None:
        deadline = time.perf_counter() + timeout
        while time.perf_counter() < deadline and self._answered < self.stats.cycles:
            time.sleep(0.01)

    def _leave(self) -> None:
        for node in self.nodes:
            try:
                node.nmt.state = "PRE-OPERATIONAL"
            except Exception:  # noqa: BLE001 - closing: a dead bus must not hide the first error
                pass
