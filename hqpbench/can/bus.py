"""Opening a python-can bus by interface name, with one clear error when it cannot be opened."""

from __future__ import annotations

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
    try:
        return can.Bus(**kwargs)
    except (can.CanError, OSError, ImportError, ValueError, NotImplementedError) as exc:
        hint = ""
        if config.interface == "socketcan":
            hint = (f"; is {config.channel} up? (sudo ip link add dev {config.channel} type vcan && "
                    f"sudo ip link set up {config.channel}; this kernel may have no CAN at all)")
        raise CanBusError(f"cannot open CAN {config.describe()}: {exc}{hint}") from None
