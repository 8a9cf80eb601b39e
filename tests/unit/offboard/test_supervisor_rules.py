"""The offboard supervisor: stop rules, which ones latch, and its config."""

from __future__ import annotations

import math

import pytest

from offboard.supervisor import Supervisor, SupervisorConfig
from typedconfig import ConfigError, load_section

GOOD = {"pose_age_s": 0.01, "heartbeat_age_s": 0.05, "cross_track_m": 0.1, "path_completed": False}


def check(s: Supervisor, t: float = 0.0, **changes: object):
    return s.check(t, **{**GOOD, **changes})  # type: ignore[arg-type]


def test_all_fresh_and_inside_the_corridor_is_ok() -> None:
    v = check(Supervisor())
    assert (v.ok, v.reason, v.latched) == (True, "ok", False)


def test_stale_pose_stops_and_resumes_when_poses_return() -> None:
    s = Supervisor()
    v = check(s, pose_age_s=0.15)
    assert not v.ok
    assert v.reason == "pose stale (0.150 s old; timeout 0.1 s)"
    assert not v.latched
    assert check(s, pose_age_s=0.02).ok


def test_pose_at_exactly_the_timeout_is_still_fresh() -> None:
    assert check(Supervisor(), pose_age_s=0.1).ok


@pytest.mark.parametrize("age", [None, math.nan, math.inf])
def test_missing_or_non_finite_pose_age_is_stale(age: float | None) -> None:
    v = check(Supervisor(), pose_age_s=age)
    assert not v.ok
    assert v.reason.startswith("pose stale")


def test_lost_heartbeat_stops_and_resumes_when_it_returns() -> None:
    s = Supervisor()
    v = check(s, heartbeat_age_s=0.6)
    assert (v.ok, v.reason) == (False, "onboard heartbeat lost (0.600 s old; timeout 0.5 s)")
    assert check(s).ok


def test_never_received_heartbeat_is_lost() -> None:
    v = check(Supervisor(), heartbeat_age_s=None)
    assert v.reason == "onboard heartbeat lost (never received; timeout 0.5 s)"


@pytest.mark.parametrize("e", [0.51, -0.51, math.nan])
def test_leaving_the_corridor_stops_and_latches(e: float) -> None:
    s = Supervisor()
    v = check(s, 1.0, cross_track_m=e)
    assert (v.ok, v.latched) == (False, True)
    assert v.reason.startswith("left the corridor")
    assert "> 0.5 m" in v.reason
    again = check(s, 2.0)
    assert (again.ok, again.reason) == (False, v.reason)
    assert s.latched_at == 1.0


def test_reset_clears_the_corridor_latch() -> None:
    s = Supervisor()
    check(s, cross_track_m=0.8)
    s.reset()
    assert check(s).ok
    assert s.latched_at is None


def test_corridor_exit_without_latch_resumes_when_back_inside() -> None:
    s = Supervisor(SupervisorConfig(latch_corridor=False))
    v = check(s, cross_track_m=0.8)
    assert (v.ok, v.latched) == (False, False)
    assert check(s, cross_track_m=0.2).ok


def test_unknown_cross_track_does_not_trip_the_corridor() -> None:
    assert check(Supervisor(), cross_track_m=None).ok


def test_path_completion_stops_and_latches() -> None:
    s = Supervisor()
    v = check(s, path_completed=True)
    assert (v.ok, v.reason, v.latched) == (False, "path complete", True)
    assert check(s, path_completed=False).reason == "path complete"


def test_first_latch_is_kept_as_the_reason() -> None:
    s = Supervisor()
    check(s, path_completed=True)
    assert check(s, cross_track_m=2.0).reason == "path complete"


def test_latch_is_reported_over_transient_causes() -> None:
    s = Supervisor()
    check(s, cross_track_m=0.9)
    v = check(s, pose_age_s=None, heartbeat_age_s=None)
    assert v.reason.startswith("left the corridor")


def test_heartbeat_loss_is_reported_before_a_stale_pose() -> None:
    v = check(Supervisor(), pose_age_s=1.0, heartbeat_age_s=1.0)
    assert v.reason.startswith("onboard heartbeat lost")


def test_changed_flags_a_new_cause_not_a_new_age() -> None:
    s = Supervisor()
    assert not check(s).changed
    assert check(s, pose_age_s=0.5).changed
    assert not check(s, pose_age_s=0.6).changed
    assert check(s, pose_age_s=0.6, heartbeat_age_s=0.9).changed
    assert check(s).changed
    assert not check(s).changed


@pytest.mark.parametrize(
    ("changes", "cause"),
    [
        ({}, "ok"),
        ({"pose_age_s": 1.0}, "pose"),
        ({"heartbeat_age_s": 1.0}, "heartbeat"),
        ({"cross_track_m": 1.0}, "corridor"),
        ({"path_completed": True}, "complete"),
    ],
)
def test_each_rule_has_a_stable_cause_code(changes: dict, cause: str) -> None:
    assert check(Supervisor(), **changes).cause == cause


def test_supervisor_config_defaults_are_100_ms_mocap_500_ms_heartbeat_half_metre_corridor() -> None:
    cfg = SupervisorConfig()
    assert (cfg.mocap_timeout, cfg.heartbeat_timeout, cfg.corridor_m) == (0.1, 0.5, 0.5)


def test_supervisor_config_out_of_range_names_key_and_range() -> None:
    with pytest.raises(ConfigError, match=r"off.yaml: supervisor.corridor_m: -1.0 is out of range"):
        load_section({"corridor_m": -1.0}, SupervisorConfig, "off.yaml", "supervisor")


def test_supervisor_config_unknown_key_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"supervisor\.corridor: unknown key"):
        load_section({"corridor": 1.0}, SupervisorConfig, "off.yaml", "supervisor")


# -- frozen mocap ---------------------------------------------------------------------------


def walk(s: Supervisor, xy_of_t, t_end: float, stride: float = 0.06, dt: float = 0.025):
    v = None
    for k in range(round(t_end / dt) + 1):
        t = k * dt
        v = check(s, t, measured_xy=xy_of_t(t), stride_m=stride)
    return v


def test_a_pose_that_does_not_move_while_walking_is_mocap_frozen_and_latches() -> None:
    s = Supervisor()
    v = walk(s, lambda t: (1.0, 2.0), 1.0)
    assert (v.ok, v.cause, v.latched) == (False, "frozen", True)
    assert v.reason.startswith("mocap frozen: the pose moved 0.0 mm in 1.00 s while walking")
    assert not check(s, 1.1, measured_xy=(1.5, 2.0), stride_m=0.06).ok


def test_a_pose_still_for_less_than_the_window_is_not_frozen() -> None:
    assert walk(Supervisor(), lambda t: (1.0, 2.0), 0.95).ok


def test_a_pose_moving_at_walking_speed_is_not_frozen() -> None:
    assert walk(Supervisor(), lambda t: (0.04 * t, 0.0), 5.0).ok


def test_a_pose_moving_less_than_the_distance_in_the_window_is_frozen() -> None:
    v = walk(Supervisor(), lambda t: (0.004 * t, 0.0), 1.5)
    assert v.cause == "frozen"


def test_a_still_pose_while_standing_or_with_a_tiny_stride_is_not_frozen() -> None:
    assert walk(Supervisor(), lambda t: (1.0, 2.0), 3.0, stride=0.0).ok
    assert walk(Supervisor(), lambda t: (1.0, 2.0), 3.0, stride=0.01).ok


def test_the_frozen_window_restarts_when_walking_pauses() -> None:
    s = Supervisor()
    walk(s, lambda t: (1.0, 2.0), 0.9)
    assert check(s, 0.95, measured_xy=(1.0, 2.0), stride_m=0.0).ok
    assert check(s, 1.2, measured_xy=(1.0, 2.0), stride_m=0.06).ok


def test_without_the_latch_frozen_clears_when_the_pose_moves_again() -> None:
    s = Supervisor(SupervisorConfig(latch_frozen=False))
    v = walk(s, lambda t: (1.0, 2.0), 1.0)
    assert (v.cause, v.latched) == ("frozen", False)
    s2 = check(s, 1.025, measured_xy=(1.02, 2.0), stride_m=0.06)
    assert s2.ok


def test_frozen_distance_and_time_come_from_the_config() -> None:
    cfg = load_section(
        {"frozen_distance_m": 0.02, "frozen_time_s": 0.5}, SupervisorConfig, "f.yaml"
    )
    v = walk(Supervisor(cfg), lambda t: (0.01 * t, 0.0), 0.5)
    assert v.cause == "frozen"
    assert "needs 20.0 mm" in v.reason
