"""Cross-process CAN (python-can's udp_multicast) stays on this machine: the loopback interface."""

import shutil
import socket
import subprocess
import sys
import textwrap

import can
import pytest

from hqpbench.can.bus import BusConfig, multicast_channel, open_bus


def test_a_multicast_bus_sends_and_receives_on_the_loopback_only():
    channel = "239.74.163.9:43191"
    a, b = open_bus(BusConfig("udp_multicast", channel)), open_bus(BusConfig("udp_multicast", channel))
    try:
        sock = a._multicast._socket
        interface = sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, 4)
        assert socket.inet_ntoa(interface) == "127.0.0.1"
        a.send(can.Message(arbitration_id=0x123, data=[1, 2, 3], is_extended_id=False))
        got = b.recv(timeout=2.0)
        assert got is not None and got.arbitration_id == 0x123 and bytes(got.data) == b"\x01\x02\x03"
    finally:
        a.shutdown()
        b.shutdown()


def test_an_interface_address_is_named_after_an_at():
    assert multicast_channel("239.74.163.2:43113@192.168.1.5") == ("239.74.163.2:43113", "192.168.1.5")
    assert multicast_channel("239.74.163.2") == ("239.74.163.2", "127.0.0.1")


NAMESPACE = textwrap.dedent("""
    set -e
    ip link set lo up
    ip link add veth0 type veth peer name veth1
    ip addr add 10.99.0.1/24 dev veth0
    ip link set veth0 up; ip link set veth1 up
    ip route add default via 10.99.0.2
    sysctl -qw net.ipv6.conf.all.disable_ipv6=1 || true
    sleep 1
    before=$(awk '/veth0:/{print $11}' /proc/net/dev)
    "$PYTHON" -m hqpbench.cli bench can --profile cia402 --duration 0.5 > "$OUT" 2>&1
    after=$(awk '/veth0:/{print $11}' /proc/net/dev)
    echo "$before $after"
""")


def test_the_cia402_bench_sends_nothing_out_of_a_veth_default_route(tmp_path):
    """The issue's measurement: in a network namespace whose default route is a veth, the bench
    with its drives in a second process sent 56,081 packets out of the veth before; now 0."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        pytest.skip("needs unshare and ip (util-linux, iproute2)")
    probe = subprocess.run(["unshare", "--net", "true"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip(f"no network namespaces here: {probe.stderr.decode().strip()}")
    out = tmp_path / "bench.txt"
    done = subprocess.run(["unshare", "--net", "bash", "-c", NAMESPACE], capture_output=True, text=True,
                          env={"PYTHON": sys.executable, "OUT": str(out), "PATH": "/usr/sbin:/usr/bin:/sbin:/bin",
                               "PYTHONPATH": ":".join(sys.path)}, timeout=300)
    assert done.returncode == 0, done.stderr + out.read_text()
    before, after = (int(v) for v in done.stdout.split())
    assert "cycle" in out.read_text()
    assert after - before == 0
