"""Every CAN option of stream and joint-sim, in every profile: it works (its effect is seen) or
it is refused in one line with exit 2; never silently ignored."""

import re
from pathlib import Path

import can
import pytest
from run_cli import hqpbench

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args, cwd):
    return hqpbench(*args, cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("can_options")
    out = _cli("run", "scenario1_prioritized", "--set", "steps=20", "--backend", "direct", "--quiet", "-o", "runs",
               cwd=tmp)
    assert out.returncode == 0, out.stderr
    run = re.search(r"run folder: (\S+)", out.stdout).group(1)
    assert _cli("dbc", "-o", "robot.dbc", cwd=tmp).returncode == 0
    assert _cli("eds", "-o", "robot.eds", cwd=tmp).returncode == 0
    assert _cli("eds", "--heartbeat-ms", "50", "-o", "heartbeat.eds", cwd=tmp).returncode == 0
    return tmp, run


def _frames(path: Path) -> list[can.Message]:
    return list(can.LogReader(str(path)))


# option -> (arguments, the profiles that read it)
STREAM = {
    "log": (["--log", "sent.log"], {"dbc", "fd", "cia402"}),
    "fd": (["--fd"], {"dbc", "fd"}),
    "dbc": (["--dbc", "robot.dbc"], {"dbc", "fd"}),
    "eds": (["--eds", "robot.eds"], {"cia402"}),
    "reply-every": (["--reply-every", "2"], {"dbc", "fd"}),
    "bitrate": (["--bitrate", "1000000"], {"dbc", "fd", "cia402"}),
    "channel": (["--channel", "options-test"], {"dbc", "fd", "cia402"}),
}


@pytest.mark.parametrize("profile", ["dbc", "fd", "cia402"])
@pytest.mark.parametrize("option", list(STREAM))
def test_stream_options_work_or_are_refused(files, profile, option):
    tmp, run = files
    args, readers = STREAM[option]
    log = tmp / f"stream_{profile}_{option}.log"
    args = [str(log) if a == "sent.log" else a for a in args]
    out = _cli("stream", run, "--profile", profile, "--interface", "virtual", "--fast", "--with-joint-sim", *args,
               cwd=tmp)
    assert "Traceback" not in out.stderr
    if profile not in readers:
        assert out.returncode == 2, out.stdout + out.stderr
        assert len(out.stderr.strip().splitlines()) == 1, out.stderr
        assert "not read by" in out.stderr, out.stderr
        return
    assert out.returncode == 0, out.stdout + out.stderr
    if option == "log":
        frames = _frames(log)
        ids = {m.arbitration_id for m in frames}
        if profile == "cia402":  # SYNC and the drives' RPDO1 (0x200 + node), read back by python-can's reader
            assert 0x80 in ids and any(0x201 <= i <= 0x27F for i in ids)
        else:
            assert len(frames) >= 20  # at least one frame a step
    if option == "reply-every":  # 20 steps, an answer every 2nd: 10 answered cycles, none missing
        assert re.search(r"answered_cycles\s+10\n", out.stdout), out.stdout
        assert re.search(r"missing_replies\s+0\n", out.stdout), out.stdout


JOINT_SIM = {
    "log": (["--log", "sent.log", "--eds", "heartbeat.eds"], {"dbc", "fd", "cia402"}),
    "fd": (["--fd"], {"dbc", "fd"}),
    "dbc": (["--dbc", "robot.dbc"], {"dbc", "fd"}),
    "eds": (["--eds", "robot.eds"], {"cia402"}),
    "reply-every": (["--reply-every", "2"], {"dbc", "fd"}),
    "dt": (["--dt", "0.01"], {"cia402"}),
    "fault": (["--fault", "3:100"], {"cia402"}),
    "bitrate": (["--bitrate", "1000000"], {"dbc", "fd", "cia402"}),
}


@pytest.mark.parametrize("profile", ["dbc", "fd", "cia402"])
@pytest.mark.parametrize("option", list(JOINT_SIM))
def test_joint_sim_options_work_or_are_refused(files, profile, option):
    tmp, _ = files
    args, readers = JOINT_SIM[option]
    log = tmp / f"sim_{profile}_{option}.log"
    args = [str(log) if a == "sent.log" else a for a in args]
    if option == "log" and profile != "cia402":
        args = args[:2]  # the EDS (drives with a heartbeat) is the cia402 side's
    out = _cli("joint-sim", "--profile", profile, "--interface", "virtual", "--duration", "0.3", *args, cwd=tmp)
    assert "Traceback" not in out.stderr
    if profile not in readers:
        assert out.returncode == 2, out.stdout + out.stderr
        assert "not read by" in out.stderr, out.stderr
        assert len([line for line in out.stderr.splitlines() if line.strip() and not line.startswith("note:")]) == 1
        return
    assert out.returncode == 0, out.stdout + out.stderr
    if option == "log":
        assert log.is_file()  # recorded (nothing asked the emulator to answer: it may be empty)
        if profile == "cia402":  # the drives' heartbeats (0x700 + node, every 50 ms), periodic frames too
            assert any(0x701 <= m.arbitration_id <= 0x77F for m in _frames(log))


def test_stream_refuses_options_that_cannot_apply(files):
    tmp, run = files
    alone = _cli("stream", run, "--interface", "virtual", "--fast", "--reply-every", "3", cwd=tmp)
    assert alone.returncode == 2 and "--reply-every: not read by a stream without --with-joint-sim" in alone.stderr
    assert len(alone.stderr.strip().splitlines()) == 1
    both = _cli("stream", run, "--interface", "virtual", "--fast", "--speed", "2", cwd=tmp)
    assert both.returncode == 2 and "--speed: not read by --fast" in both.stderr


def test_joint_sim_on_the_virtual_bus_says_where_to_go(files):
    tmp, _ = files
    out = _cli("joint-sim", "--interface", "virtual", "--duration", "0.2", cwd=tmp)
    assert out.returncode == 0, out.stderr
    assert "reaches only its own process" in out.stderr and "--with-joint-sim" in out.stderr
