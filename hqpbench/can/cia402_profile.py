"""The ``cia402`` profile: CANopen drives in cyclic synchronous position mode, driven by
``Cia402Master`` and emulated by ``DriveEmulator``, both loading one EDS."""

from __future__ import annotations

from .cia402 import RPDO_BYTES, TPDO_BYTES, Cia402Master, cycle_frames
from .profile import CanProfile, Joints
from .session import open_recorded
from .timing import bus_budget


def drives_and_eds(joints: list[str], settings, dt: float):
    """The joints' drives (the defaults, then the settings' ``drives:`` per joint) and the EDS file
    both sides load: the settings' own, or one generated into a temporary file."""
    import tempfile
    from dataclasses import replace

    from ..exceptions import CanConfigError
    from .eds import default_drives, eds_text

    unknown = sorted(set(settings.drives) - set(joints))
    if unknown:
        raise CanConfigError(f"can.drives names {', '.join(map(repr, unknown[:5]))}, not a joint of the robot")
    drives = [replace(d, **{("node_id" if k == "node" else k): v for k, v in settings.drives.get(d.joint, {}).items()})
              for d in default_drives(list(joints))]
    ids = [d.node_id for d in drives]
    if len(set(ids)) != len(ids):
        twice = sorted({i for i in ids if ids.count(i) > 1})
        raise CanConfigError(f"node id(s) {twice} given to two joints (the defaults number joint i as node i + 1); "
                             "give every joint of can.drives a free node")
    if settings.eds:
        from .eds import read_eds

        read_eds(settings.eds)  # one clear line for a file that is not an EDS, before any bus opens
        return drives, settings.eds
    handle = tempfile.NamedTemporaryFile("w", suffix=".eds", prefix="hqpbench-", delete=False)
    with handle:
        handle.write(eds_text("robot", drives, dt))
    return drives, handle.name


class Cia402Profile(CanProfile):
    name = "cia402"
    summary = "CANopen CiA 402 drives in cyclic synchronous position mode (RPDOs, SYNC, TPDOs), from an EDS"
    reads = ("eds", "drives", "closed_loop", "drive_model", "drive_models", "fault")
    emulator_options = ("fault", "dt")
    emulator_name = "CiA 402 drive emulator"
    emulator_in_process = False

    def __init__(self, joints: Joints, settings, dt: float):
        super().__init__(joints, settings, dt)
        self.drives, self.eds = drives_and_eds(joints.names, settings, dt)  # refused before any bus opens

    def rpdo_bytes(self) -> int:
        from .eds import maps_velocity_offset

        return RPDO_BYTES + 4 * maps_velocity_offset(self.eds)

    def budget(self, rate: float, check: bool = True) -> dict:
        """An RPDO per drive, the SYNC and a TPDO per drive; ``buses``: how many classic buses
        the drives need at ``rate`` (each with its own SYNC)."""
        rpdo, n = self.rpdo_bytes(), len(self.drives)
        return bus_budget(cycle_frames(n, rpdo), rate, self.settings.bus, check,
                          per_joint=[(rpdo, False), (TPDO_BYTES, False)], joints=n,
                          what=f"cia402: {n} drives",
                          advice=f"a drive costs an RPDO of {rpdo} bytes and a TPDO of {TPDO_BYTES}: lower the rate or "
                                 "split the drives over more buses")

    def open(self, rate: float | None = None) -> Cia402Master:
        """A started master on a bus of its own (every drive in operation enabled)."""
        if rate is not None:
            self.budget(rate)
        master = Cia402Master(open_recorded(self.settings), self.drives, self.eds, self.dt)
        try:
            master.start()
        except BaseException:
            master.close()
            raise
        return master

    def emulator(self, log: bool = False, fault: tuple | None = None):
        from .bus import open_bus
        from .drive_sim import DriveEmulator

        models = self.drive_models()  # refused before the bus opens
        bus = open_recorded(self.settings) if log else open_bus(self.settings.bus)
        ideal = all(m.ideal for m in models) and not self.settings.closed_loop
        # open loop keeps the rate-limited drive of before; a model (or a closed loop, whose
        # drives must report what they were told) steps the drive model instead
        return DriveEmulator(bus, self.drives, self.eds, self.dt, fault=fault or self.settings.fault,
                             models=None if ideal else models,
                             seed=self.settings.seed)
