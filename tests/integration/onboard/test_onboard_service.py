"""The onboard service on the MuJoCo driver in lockstep, over real zenoh on loopback.

Each test drives ``OnboardService.tick`` with a LockstepClock and talks to it from a second zenoh
session, as an offboard would.
"""

from __future__ import annotations

import math
import struct
import time

import numpy as np

from simulation.mocap_stream import MocapStreamConfig
from tests.integration.onboard.conftest import Harness, wait_until
from wire.protocol import FLAG_STOP, MAGIC, EStop, EStopAction, Mode, Sender
from wire.telemetry import read_log

HEADER = struct.Struct("<4sBBHQQq")
COMMAND = struct.Struct("<dddI")


def raw_command(
    left: float,
    right: float,
    spine: float = 0.0,
    *,
    session: int = 0xABCDEF,
    seq: int = 1,
    stamp_ns: int | None = None,
    version: int = 2,
    flags: int = 0,
) -> bytes:
    """A Command built byte by byte, so it can carry what the encoder refuses."""
    stamp = time.time_ns() if stamp_ns is None else stamp_ns
    head = HEADER.pack(MAGIC, version, 1, COMMAND.size, session, seq, stamp)
    return head + COMMAND.pack(left, right, spine, flags)


def in_limits(h: Harness, q: np.ndarray) -> bool:
    robot = h.svc.robot
    return bool(np.all(q >= robot.lower - 1e-9) and np.all(q <= robot.upper + 1e-9))


def test_fresh_commands_make_it_walk(harness) -> None:
    h = harness()
    x0 = h.driver.trunk_pose().position[0]
    h.walk(400, 0.06, 0.06)  # 2 s
    assert h.svc.modes.mode is Mode.WALK
    assert h.driver.trunk_pose().position[0] - x0 > 0.03
    state = h.svc.state()
    assert state.mode is Mode.WALK
    assert state.last_cmd_seq == h.sender.seq
    assert in_limits(h, np.array(state.applied))


def test_stale_commands_give_safe_stop_within_timeout_plus_two_periods(harness) -> None:
    h = harness()
    h.walk(100)
    assert h.command(0.05, 0.05)
    t_last = h.clock.now()  # the command was stamped with this tick's loop time
    cfg = h.svc.cfg
    while h.tick().mode is Mode.WALK:
        assert h.clock.now() - t_last < 1.0, "never left WALK"
    assert h.svc.modes.mode is Mode.SAFE_STOP
    assert h.svc.modes.reason == "command stale"
    assert h.clock.now() - t_last <= cfg.modes.cmd_timeout + 2 * cfg.period


def test_safe_stop_ramps_the_strides_to_zero_and_stands(harness) -> None:
    h = harness()
    h.walk(200)
    h.tick(400)  # 2 s without commands
    status = h.svc.controller.status
    assert h.svc.modes.mode is Mode.SAFE_STOP
    assert status.applied.left == 0.0 and status.applied.right == 0.0
    assert status.activity == 0.0


def test_fresh_commands_resume_walking_after_safe_stop(harness) -> None:
    h = harness()
    h.walk(100)
    h.tick(100)
    assert h.svc.modes.mode is Mode.SAFE_STOP
    h.walk(20)
    assert h.svc.modes.mode is Mode.WALK


def test_stop_command_gives_safe_stop(harness) -> None:
    h = harness()
    h.walk(50)
    assert h.command(0.0, 0.0, 0.0, FLAG_STOP)
    assert h.tick().mode is Mode.SAFE_STOP
    assert h.svc.modes.reason == "stop command"


def test_invalid_messages_are_counted_by_reason_and_never_applied(harness) -> None:
    h = harness()
    now = time.time_ns()
    cases = {
        "truncated": raw_command(0.05, 0.05)[:40],
        "magic": b"XXXX" + raw_command(0.05, 0.05)[4:],
        "version": raw_command(0.05, 0.05, version=9),
        "non_finite": raw_command(math.nan, 0.05),
        "out_of_range": raw_command(0.5, 0.05),
        "stale": raw_command(0.05, 0.05, stamp_ns=now - 5_000_000_000),
        "future": raw_command(0.05, 0.05, stamp_ns=now + 5_000_000_000),
    }
    for buf in cases.values():
        h.send_raw(buf)
    h.tick(20)
    state = h.svc.state()
    assert state.mode is Mode.STAND
    assert state.last_cmd_seq is None
    assert h.svc.command_validator.accepted == 0
    assert {k: state.rejections.get(k) for k in cases} == dict.fromkeys(cases, 1)
    assert h.svc.controller.status.activity == 0.0


def test_replayed_command_is_refused(harness) -> None:
    h = harness()
    buf = raw_command(0.05, 0.05, session=77, seq=5)
    h.send_raw(buf)
    h.send_raw(buf)
    assert h.svc.command_validator.accepted == 1
    assert h.svc.rejections() == {"replayed": 1}


def test_second_session_is_refused_while_the_lease_is_live(harness) -> None:
    h = harness()
    h.walk(20, 0.05, 0.05)
    intruder = Sender()
    assert not h.command(-0.05, -0.05, sender=intruder)
    h.tick()
    state = h.svc.state()
    assert state.rejections == {"lease": 1}
    assert state.last_cmd_seq == h.sender.seq
    assert h.svc.command_validator.lease_holder == h.sender.session


def test_estop_latches_until_reset_then_walks_once_armed(harness) -> None:
    h = harness()
    h.walk(50)
    h.estop()
    assert h.tick().mode is Mode.ESTOP
    held = h.svc.state().applied
    h.walk(40)  # fresh commands do not leave ESTOP
    assert h.svc.modes.mode is Mode.ESTOP
    assert h.svc.state().applied == held
    h.estop(EStopAction.RESET)
    assert h.tick().mode is Mode.STAND
    h.walk(40)  # the reset left the robot disarmed
    assert h.svc.modes.mode is Mode.STAND
    assert h.svc.state().mode_reason == "disarmed: reset after e-stop, waiting for arm"
    h.estop(EStopAction.ARM)
    h.walk(10)
    assert h.svc.modes.mode is Mode.WALK


def test_an_estop_stamped_5_s_in_the_past_is_applied_and_the_override_logged(
    harness, caplog
) -> None:
    h = harness()
    h.walk(50)
    h.send_raw(Sender().seal(EStop(EStopAction.ESTOP), time.time_ns() - 5_000_000_000), "estop")
    assert h.tick().mode is Mode.ESTOP
    assert h.svc.estop_validator.overridden == {"stale": 1}
    assert "estop" not in h.svc.rejections_by_key
    assert "e-stop applied although it failed the stale check" in caplog.text


def test_the_state_confirming_an_estop_goes_out_in_the_tick_that_applies_it(harness) -> None:
    import dataclasses

    from onboard.config import load_onboard_config

    loop = dataclasses.replace(load_onboard_config().loop, state_rate_hz=1.0)  # every 200 ticks
    h = harness(loop=loop)
    h.walk(50)
    h.estop()
    h.tick()
    assert wait_until(lambda: any(s.mode is Mode.ESTOP for s in h.states))


def test_injected_driver_fault_latches_fault_with_torque_off(harness) -> None:
    h = harness()
    h.walk(50)
    h.driver.inject_fault("LF_knee", "overload (injected)")
    h.walk(20)
    state = h.svc.state()
    assert state.mode is Mode.FAULT
    assert not h.driver.sim.torque
    assert any("LF_knee" in f for f in state.faults)
    h.walk(40)  # commands do not leave FAULT
    assert h.svc.modes.mode is Mode.FAULT
    assert wait_until(lambda: bool(h.states) and h.states[-1].mode is Mode.FAULT)
    assert any("LF_knee" in f for f in h.states[-1].faults)


def test_reset_after_a_cleared_fault_reopens_the_driver_and_stands(harness) -> None:
    h = harness()
    h.driver.inject_fault("spine_2", "injected")
    h.tick(3)
    assert h.svc.modes.mode is Mode.FAULT
    h.estop(EStopAction.RESET)
    assert h.tick().mode is Mode.STAND
    assert h.driver.sim.torque
    assert h.svc.state().faults == ()


def test_lost_offboard_heartbeat_gives_safe_stop_link_lost(harness) -> None:
    h = harness()
    h.heartbeat()
    limit = h.svc.cfg.loop.link_timeout_s
    h.walk(20)
    assert h.svc.modes.mode is Mode.WALK
    h.walk(round(limit / h.svc.cfg.period) + 10)  # commands keep coming, heartbeats do not
    assert h.svc.modes.mode is Mode.SAFE_STOP
    assert h.svc.modes.reason == "link lost"


def test_state_heartbeat_and_mocap_are_published_at_their_rates(harness) -> None:
    h = harness()
    cfg = h.svc.cfg
    t_start = h.clock.now()  # messages already in flight from connect() are older than this
    sim_start = h.driver.sim_time
    # Frames captured during the stand-up may still be in flight; those of this second are later.
    wall_start_ns = time.time_ns()
    h.tick(200)  # 1 s
    expect_states = round(cfg.loop.state_rate_hz)
    expect_beats = round(cfg.loop.heartbeat_rate_hz)
    expect_poses = round(MocapStreamConfig().rate_hz)

    def states() -> list:
        return [s for s in h.states if s.sim_time_s > sim_start + 1e-9]

    def beats() -> list:
        return [b for b in h.heartbeats if b.uptime_s > t_start + 1e-9]

    def poses() -> list:
        return [p for p in h.poses if p.capture_ns > wall_start_ns]

    assert wait_until(
        lambda: (
            len(states()) >= expect_states
            and len(beats()) >= expect_beats
            and len(poses()) >= expect_poses
        )
    )
    assert len(states()) == expect_states
    assert len(beats()) == expect_beats
    assert expect_poses <= len(poses()) <= expect_poses + 1
    pose = h.poses[-1]
    assert pose.tracked
    assert np.allclose(pose.position, h.driver.trunk_pose().position, atol=0.01)
    s = h.states[-1]
    assert s.driver == "mujoco" and s.sim_time_s is not None and len(s.measured) == 19


def test_telemetry_log_holds_commands_rejections_modes_states_and_poses(harness, tmp_path) -> None:
    from onboard.config import TelemetryConfig

    h = harness(telemetry=TelemetryConfig(log_dir=str(tmp_path)))
    h.walk(60)
    h.send_raw(raw_command(math.inf, 0.0))
    h.tick(100)
    h.svc.close()
    (log,) = tmp_path.glob("onboard-*.mcap")
    channels = {channel for channel, _t, _msg in read_log(log)}
    assert {"/cmd", "/rejection", "/mode", "/state", "/pose"} <= channels
    reasons = [m["reason"] for c, _t, m in read_log(log) if c == "/mode"]
    assert reasons[:4] == [
        "disarmed: waiting for arm",
        "armed",
        "fresh command",
        "command stale",
    ]


def test_run_until_ticks_then_closes_everything(harness) -> None:
    h = harness()
    h.svc.run(until=0.5)
    assert h.svc.ticks >= 99
    assert h.driver.state.value == "closed"
    assert h.svc.link._closed


def test_the_bare_service_publishes_no_mocap_and_no_simulated_time(harness) -> None:
    h = harness(simulated_extras=False)
    h.tick(200)
    assert wait_until(lambda: len(h.states) >= 10)
    assert h.poses == []
    assert all(s.sim_time_s is None for s in h.states)
