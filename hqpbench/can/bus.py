"""Opening a python-can bus by interface name, with one clear error when it cannot be opened."""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..exceptions import CanBusError

#: the channel of an interface when none is given: a virtual bus's name, python-can's multicast
#: group (a name such as "hqpbench" is no address: "Name or service not known"), the first vcan
DEFAULT_CHANNELS = {"virtual": "hqpbench", "udp_multicast": "239.74.163.2", "socketcan": "vcan0"}


@dataclass(frozen=True)
class BusConfig:
    interface: str = "virtual"
    channel: str | None = None  # None: DEFAULT_CHANNELS of the interface (python-can's own default beyond)
    bitrate: int | None = None
    fd: bool = False
    data_bitrate: int | None = None  # [bit/s] CAN FD data phase, for the bus budget (the link sets it)

    def __post_init__(self) -> None:
        if self.channel is None and self.interface in DEFAULT_CHANNELS:
            object.__setattr__(self, "channel", DEFAULT_CHANNELS[self.interface])

    def describe(self) -> str:
        return f"interface {self.interface!r}, channel {self.channel!r}"


class RecordingBus:
    """A python-can bus whose sent frames also reach ``recorders`` (listeners such as
    ``can.Logger``): the ``--log`` of the sides that do not stream through a Streamer (the
    CiA 402 master and drives, the joint emulator). Everything else is the bus's own."""

    def __init__(self, bus, recorders):
        self._bus, self._recorders = bus, list(recorders)
        self._tasks: list = []

    def send(self, msg, timeout=None) -> None:
        import time

        self._bus.send(msg, timeout)
        if not msg.timestamp:  # canopen's frames carry none
            msg.timestamp = time.time()
        for recorder in self._recorders:
            recorder.on_message_received(msg)

    def send_periodic(self, msgs, period: float, duration: float | None = None, store_task: bool = True, **kwargs):
        """Periodic frames (canopen's heartbeats) sent through :meth:`send`, so they are recorded."""
        import threading

        from can.broadcastmanager import ThreadBasedCyclicSendTask

        task = ThreadBasedCyclicSendTask(self, threading.Lock(), msgs, period, duration)
        self._tasks.append(task)
        return task

    def stop_all_periodic_tasks(self, remove_tasks: bool = True) -> None:
        for task in self._tasks:
            task.stop()
        self._tasks = []
        self._bus.stop_all_periodic_tasks(remove_tasks)

    def shutdown(self) -> None:
        for task in self._tasks:
            task.stop()
        self._tasks = []
        try:
            self._bus.shutdown()
        finally:
            for recorder in self._recorders:
                recorder.stop()
            self._recorders = []

    def __getattr__(self, name):
        return getattr(self._bus, name)


def open_bus(config: BusConfig):
    """A ``can.BusABC`` for the configuration; any failure is a CanBusError naming it."""
    import can

    if config.interface not in can.VALID_INTERFACES:
        raise CanBusError(f"unknown CAN interface {config.interface!r}; python-can knows: "
                          f"{', '.join(sorted(can.VALID_INTERFACES))}")
    kwargs = {"interface": config.interface, "channel": config.channel, "fd": config.fd}
    if config.bitrate is not None:
        kwargs["bitrate"] = config.bitrate
    if config.interface == "virtual":
        kwargs["receive_own_messages"] = False
    local = None
    if config.interface == "udp_multicast" and config.channel:
        group, local = multicast_channel(config.channel)
        kwargs["channel"] = group
        if ":" in group and re.fullmatch(r"[\d.]+:\d+", group):
            # GROUP:PORT. Linux hands every group joined on a port to each socket bound to it, so
            # separate buses (can.buses) need separate ports, not only separate groups
            group, port = group.rsplit(":", 1)
            kwargs.update(channel=group, port=int(port))
    try:
        bus = _open_local_multicast(can, kwargs, local) if local is not None else can.Bus(**kwargs)
    except (can.CanError, OSError, ImportError, ValueError, NotImplementedError) as exc:
        hint = ""
        if config.interface == "socketcan":
            hint = (f"; is {config.channel} up? (sudo ip link add dev {config.channel} type vcan && "
                    f"sudo ip link set up {config.channel}; this kernel may have no CAN at all)")
        raise CanBusError(f"cannot open CAN {config.describe()}: {exc}{hint}") from None
    if config.interface == "socketcan":
        _deepen_receive_queue(bus)
    return bus


LOOPBACK = "127.0.0.1"


def multicast_channel(channel: str) -> tuple[str, str]:
    """(GROUP or GROUP:PORT, local interface address) of a udp_multicast channel: frames stay on
    this machine (the loopback interface) unless the channel names an interface address after
    an ``@``, e.g. ``239.74.163.2:43113@192.168.1.5``."""
    group, _, local = channel.partition("@")
    return group, local or LOOPBACK


def _local_multicast_class(local: str):
    """python-can's multicast socket class, joining and sending on the interface of address
    ``local`` only (by default the loopback).

    python-can joins its group on INADDR_ANY and sends through the default route's interface:
    measured in a network namespace whose default route was a veth, ``bench can --profile
    cia402`` sent 56,081 packets out of it in one run, and two users of one LAN answered each
    other's SDOs. This socket joins on ``local`` and sets IP_MULTICAST_IF and IP_MULTICAST_LOOP
    before anything is sent, so that no packet, not even the group's IGMP report, leaves by
    another interface.
    """
    import socket
    import struct

    from can.interfaces.udp_multicast import bus as udp

    class LocalMulticast(udp.GeneralPurposeUdpMulticastBus):
        def _create_socket(self, address_family):
            sock = socket.socket(address_family, socket.SOCK_DGRAM)
            try:
                ttl = struct.pack("@I", self.hop_limit)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                if hasattr(socket, "SO_REUSEPORT"):
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
                try:
                    sock.setsockopt(socket.SOL_SOCKET, udp.SO_TIMESTAMPNS, 1)
                    self.timestamp_nanosecond = True
                except OSError:
                    self.timestamp_nanosecond = False
                group = socket.inet_pton(address_family, self.group)
                if address_family == socket.AF_INET:
                    address = socket.inet_aton(socket.gethostbyname(local))
                    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, ttl)
                    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, address)
                    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
                    sock.bind(("", self.port))
                    sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, group + address)
                else:
                    index = socket.if_nametoindex("lo" if local in (LOOPBACK, "::1") else local)
                    sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_HOPS, ttl)
                    sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_IF, index)
                    sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_LOOP, 1)
                    sock.bind(("", self.port))
                    sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_JOIN_GROUP, group + struct.pack("@I", index))
                return sock
            except OSError:
                sock.close()
                raise

    return udp, LocalMulticast


def _open_local_multicast(can, kwargs: dict, local: str):
    """``can.Bus(**kwargs)`` of udp_multicast with its socket on ``local`` (_local_multicast_class)."""
    udp, local_class = _local_multicast_class(local)
    original = udp.GeneralPurposeUdpMulticastBus
    udp.GeneralPurposeUdpMulticastBus = local_class  # read by UdpMulticastBus.__init__, in this thread
    try:
        return can.Bus(**kwargs)
    finally:
        udp.GeneralPurposeUdpMulticastBus = original


RECEIVE_BUFFER = 4 << 20  # [bytes] about 5000 frames at the 770 bytes of kernel bookkeeping each takes


def _deepen_receive_queue(bus) -> None:
    """A SocketCAN socket queues about 280 frames by default (net.core.rmem_default 212992
    bytes, a frame costing about 770 of them: measured in CI's VM); past that the kernel drops
    frames unseen, which a Python emulator starved of CPU on a loaded machine meets within a
    fraction of a second of a 28-joint stream (tests/test_can_vcan.py). Ask for RECEIVE_BUFFER:
    beyond rmem_max when privileged (SO_RCVBUFFORCE), else up to rmem_max (doubled by Linux)."""
    import socket

    sock = getattr(bus, "socket", None)
    if sock is None:
        return
    # Python's socket module does not name SO_RCVBUFFORCE; Linux (where SocketCAN lives) numbers it 33
    for option in (getattr(socket, "SO_RCVBUFFORCE", 33), socket.SO_RCVBUF):
        try:
            sock.setsockopt(socket.SOL_SOCKET, option, RECEIVE_BUFFER)
            return
        except OSError:  # not privileged: the plain option, capped at rmem_max
            continue
