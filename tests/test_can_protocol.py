"""The DBC protocol: frames decode (with cantools alone, from the shipped file) to the run's
trajectory within quantisation, in order, once each; out-of-range commands are refused."""

from pathlib import Path

import cantools
import numpy as np
import pytest

from hqpbench.can import CommandProtocol, JointTrajectory
from hqpbench.can.protocol import COMMAND_BASE_ID, SYNC_ID, robot_database, shipped_dbc
from hqpbench.exceptions import CanConfigError, CanProtocolError
from hqpbench.experiment import load_experiment, run_experiment
from hqpbench.robot import load_robot

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory):
    config = load_experiment(ROOT / "experiments" / "scenario1_prioritized.yaml", [("steps", 40)])
    return JointTrajectory.from_run(run_experiment(config, out_dir=tmp_path_factory.mktemp("runs")).path)


def _protocol(traj):
    return CommandProtocol.default(traj.joints, traj.lower, traj.upper, traj.velocity_limit)


def test_shipped_dbc_is_the_robot_default_and_the_run_default(trajectory):
    robot = load_robot("hrp2_standin")
    try:
        generated = robot_database(robot).as_dbc_string()
    finally:
        robot.close()
    assert shipped_dbc("hrp2_standin").read_bytes() == generated.encode(), \
        "run: hqpbench dbc -o hqpbench/data/hrp2_standin.dbc"
    assert _protocol(trajectory).db.as_dbc_string() == generated  # limits stored in the run's manifest
    db = cantools.database.load_file(str(shipped_dbc("hrp2_standin")), strict=True)
    knee = db.get_message_by_name("JOINT_CMD_RLEG_JOINT3").get_signal_by_name("position")
    assert (knee.minimum, knee.maximum) == (-0.0349066, 2.61799)  # the published limits
    assert len(db.messages) == 2 * 28 + 1


def test_frames_decode_to_the_trajectory_within_quantisation(trajectory):
    protocol = _protocol(trajectory)
    db = cantools.database.load_file(str(shipped_dbc("hrp2_standin")), strict=True)  # an independent reader
    frames = [f for k in range(trajectory.steps) for f in protocol.encode_step(k, trajectory.positions[k],
                                                                                   trajectory.velocities[k])]
    n = len(trajectory.joints)
    assert len(frames) == trajectory.steps * (n + 1)
    for k in range(trajectory.steps):
        cycle = frames[k * (n + 1):(k + 1) * (n + 1)]
        assert [fid for fid, _ in cycle] == [COMMAND_BASE_ID + i for i in range(n)] + [SYNC_ID]  # in order, once
        sync = db.decode_message(SYNC_ID, cycle[-1][1])
        assert sync["step"] == k and sync["counter"] == k % 256 and sync["joints"] == n
        for i, (fid, payload) in enumerate(cycle[:-1]):
            values = db.decode_message(fid, payload)
            assert abs(values["position"] - trajectory.positions[k, i]) <= 0.5e-6 + 1e-12
            assert abs(values["velocity"] - trajectory.velocities[k, i]) <= 0.5e-3 + 1e-12
            assert values["counter"] == k % 256


def test_out_of_range_commands_are_refused_not_wrapped(trajectory):
    protocol = _protocol(trajectory)
    positions = trajectory.positions[0].copy()
    knee = trajectory.joints.index("RLEG_JOINT3")
    positions[knee] = 2.7  # beyond the 2.61799 rad limit
    with pytest.raises(CanProtocolError, match=r"step 7, joint RLEG_JOINT3: refused by JOINT_CMD_RLEG_JOINT3"):
        protocol.encode_step(7, positions, trajectory.velocities[0])
    velocities = trajectory.velocities[0].copy()
    velocities[0] = 40.0
    with pytest.raises(CanProtocolError, match="RLEG_JOINT0"):
        protocol.encode_step(0, trajectory.positions[0], velocities)


def test_a_users_dbc_with_a_mapping(tmp_path, trajectory):
    """Other message and signal names, mapped per joint in the can: section."""
    from cantools.database.conversion import BaseConversion

    messages = [cantools.database.Message(0x300 + i, f"SET_{j}", 8, [
        cantools.database.Signal("pos", 0, 32, is_signed=True, conversion=BaseConversion.factory(scale=1e-5),
                                 minimum=-4.0, maximum=4.0),
        cantools.database.Signal("seq", 32, 8)]) for i, j in enumerate(trajectory.joints)]
    messages.append(cantools.database.Message(0x7F, "SYNC", 6, [
        cantools.database.Signal("step", 0, 32), cantools.database.Signal("counter", 32, 8),
        cantools.database.Signal("joints", 40, 8)]))
    path = tmp_path / "user.dbc"
    path.write_text(cantools.database.Database(messages).as_dbc_string())
    mapping = {j: {"command": f"SET_{j}", "position": "pos", "velocity": None, "counter": "seq"}
               for j in trajectory.joints}
    protocol = CommandProtocol.from_dbc(path, trajectory.joints, mapping)
    frames = protocol.encode_step(3, trajectory.positions[3], trajectory.velocities[3])
    assert frames[0][0] == 0x300 and frames[-1][0] == 0x7F
    index, pos, vel, counter = protocol.decode_joint(*frames[5])
    assert index == 5 and abs(pos - trajectory.positions[3, 5]) <= 0.5e-5 + 1e-12 and np.isnan(vel)
    with pytest.raises(CanConfigError, match=r"joint 'RLEG_JOINT0': no message 'NOPE' in the DBC"):
        CommandProtocol.from_dbc(path, trajectory.joints, {"RLEG_JOINT0": {"command": "NOPE"}})
