"""The `salamander monitor` line: arming, the recorder and the peer clock estimates."""

from __future__ import annotations

from onboard.service import state_dict
from salamander.commands.monitor import format_line
from wire.protocol import Header, LogState, Mode, PeerClock, State


def _state(**kw: object) -> State:
    base = dict(
        mode=Mode.WALK,
        mode_reason="fresh command",
        last_cmd_seq=3,
        last_cmd_age_s=0.01,
        measured=(),
        applied=(),
        clamp_count=0,
        rejections={},
        period_p50_s=0.005,
        period_p99_s=0.006,
        period_max_s=0.007,
        overruns=0,
        faults=(),
        driver="mujoco",
        header=Header(1, 1, 1_700_000_000_000_000_000),
    )
    return State(**{**base, **kw})  # type: ignore[arg-type]


def test_the_line_shows_each_peer_clock_with_its_uncertainty_and_round_trip() -> None:
    s = _state(clocks=(PeerClock(0xABCD1234, -3.00012, 0.0002, 0.0004, 0),))
    line = format_line(state_dict(s, 1.0))
    assert "clock 1234 -3.0001s±0.2ms rtt 0.4ms" in line
    assert "JUMPS" not in line


def test_the_line_flags_clock_jumps_a_failed_log_and_dropped_records() -> None:
    s = _state(clocks=(PeerClock(5, 0.0, 0.0, 0.0, 2),), log_state=LogState.FAILED, log_dropped=7)
    line = format_line(state_dict(s, 1.0))
    assert "JUMPS 2" in line
    assert "log failed (7 dropped)" in line


def test_the_line_says_whether_the_robot_is_armed() -> None:
    assert " disarmed " in format_line(state_dict(_state(), 1.0))
    assert " armed " in format_line(state_dict(_state(armed=True), 1.0))
