"""Frame timing and the one bus budget every profile checks before its bus opens.

The budget counts worst-case bits (every stuff bit a frame can need) in both phases of each
frame: the arbitration and end of frame at the nominal bit rate, the data phase at the data
bit rate. MAX_LOAD = 0.7: above it, a 1 kHz cycle leaves too little room for the joints'
answers, heartbeats and an error frame's retransmission inside the period, and low-priority
frames' latency grows without bound as the load nears 1 (the usual engineering margin for
periodic CAN traffic is 20-30 %).
"""

from __future__ import annotations

import math

from ..exceptions import CanConfigError

MAX_LOAD = 0.7
UNTIMED_INTERFACES = ("virtual", "udp_multicast")  # python-can buses without a bit rate: load reported only
NOMINAL_BITRATE = 1_000_000  # [bit/s] defaults when the bus settings give none
DATA_BITRATE = 5_000_000

#: a cycle's frames: (payload bytes, CAN FD) each
Frames = list[tuple[int, bool]]


def frame_bits(payload_bytes: int, fd: bool, brs: bool = True) -> tuple[int, int]:
    """Worst-case bits of one data frame with an 11-bit id: (at the nominal rate, at the data rate).

    Classic: 44 + 8 n framing and data bits, plus a stuff bit every 4 bits of the 34 + 8 n
    stuffed ones, plus 3 bits of interframe space. FD: arbitration (SOF, id, RRS, IDE, FDF, res,
    BRS: 17 bits, stuffed) and the tail (CRC delimiter, ACK, delimiter, EOF, IFS: 13 bits) at the
    nominal rate; ESI, DLC, data, stuff count and CRC (17 bits up to 16 bytes, 21 above) with
    their stuff bits (dynamic in ESI to data, fixed every 4 bits in the CRC field) at the data
    rate, or everything at the nominal rate without bit-rate switching.
    """
    if not fd:
        return 44 + 8 * payload_bytes + (34 + 8 * payload_bytes - 1) // 4 + 3, 0
    arbitration = 17 + (17 - 1) // 4
    tail = 13
    crc = 17 if payload_bytes <= 16 else 21
    data = 1 + 4 + 8 * payload_bytes
    data += data // 4  # dynamic stuffing, worst case
    data += 4 + crc + math.ceil((4 + crc) / 4)  # stuff count, CRC and their fixed stuff bits
    return (arbitration + tail, data) if brs else (arbitration + tail + data, 0)


def _seconds(frames: Frames, nominal: float, data_rate: float) -> tuple[int, int, float]:
    bits_nominal = bits_data = 0
    for size, fd in frames:
        a, b = frame_bits(size, fd)
        bits_nominal += a
        bits_data += b
    return bits_nominal, bits_data, bits_nominal / nominal + bits_data / data_rate


def bus_budget(frames: Frames, rate: float, bus=None, check: bool = True, per_joint: Frames | None = None,
               joints: int | None = None, what: str = "the stream",
               advice: str = "lower the rate or split the joints over more buses") -> dict:
    """The worst-case load of ``frames`` sent ``rate`` times a second on ``bus`` (a BusConfig;
    1 Mbit/s nominal and 5 Mbit/s data when it names none).

    ``max_rate`` is the highest rate within MAX_LOAD. Given the frames one joint adds
    (``per_joint``) and ``joints``, ``buses`` is how many buses the joints need at ``rate`` when
    each bus repeats the rest (its SYNC); None when not even one joint fits. Refused (one
    CanConfigError naming ``what``, the load, the bound and ``advice``) above MAX_LOAD when ``check`` and
    the bus has a bit rate (python-can's virtual and multicast buses have none: reported only).
    """
    nominal = getattr(bus, "bitrate", None) or NOMINAL_BITRATE
    data_rate = getattr(bus, "data_bitrate", None) or DATA_BITRATE
    bits_nominal, bits_data, seconds = _seconds(frames, nominal, data_rate)
    result = {"frames_per_cycle": len(frames), "bits_nominal": bits_nominal, "bits_data": bits_data,
              "cycle_us": seconds * 1e6, "load": seconds * rate, "nominal_bitrate": nominal, "data_bitrate": data_rate,
              "rate": rate, "max_load": MAX_LOAD, "max_rate": MAX_LOAD / seconds if seconds else math.inf}
    if per_joint is not None and joints:
        one = _seconds(per_joint, nominal, data_rate)[2]
        shared = seconds - joints * one  # what every bus repeats
        fit = int((MAX_LOAD / rate - shared) // one) if rate > 0 else joints
        result["buses"] = math.ceil(joints / fit) if fit >= 1 else None
    timed = bus is not None and getattr(bus, "interface", None) not in UNTIMED_INTERFACES
    if check and timed and result["load"] > MAX_LOAD:
        raise CanConfigError(
            f"{what} at {rate:g} Hz: {len(frames)} frames a cycle ({bits_nominal} bits at {nominal / 1e6:g} Mbit/s"
            + (f" + {bits_data} at {data_rate / 1e6:g} Mbit/s" if bits_data else "")
            + f", worst-case stuffing) load the bus {100 * result['load']:.0f} %, above the {100 * MAX_LOAD:.0f} % "
            f"bound; this bus carries them up to {result['max_rate']:.0f} Hz; "
            + (advice.replace("more buses", f"{result['buses']} buses") if result.get("buses") else advice))
    return result


def budget_text(load: dict) -> str:
    """One line for a person: frames, bits, cycle time and load against the bound (a line per
    bus when there are several)."""
    if "per_bus" in load:
        return "\n".join(f"{b['channel']}: " + budget_text(b) for b in load["per_bus"])
    return (f"bus budget: {load['frames_per_cycle']} frames a cycle, {load['bits_nominal']} bits at "
            f"{load['nominal_bitrate'] / 1e6:g} Mbit/s + {load['bits_data']} at {load['data_bitrate'] / 1e6:g} Mbit/s "
            f"(worst-case stuffing) = {load['cycle_us']:.0f} us; load {100 * load['load']:.0f} % at "
            f"{load['rate']:g} Hz (bound {100 * load['max_load']:.0f} %)")
