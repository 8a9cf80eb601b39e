"""The onboard mode machine: transitions with reasons, arming, latches, outputs and config."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from onboard.modes import Mode, ModeConfig, ModeMachine, SafeStopRecovery
from typedconfig import ConfigError, load_section
from wire.command import STOP, LocomotionCommand

WALK_CMD = LocomotionCommand(0.05, 0.04, 0.1)


@dataclass(frozen=True)
class In:
    """One tick's inputs (defaults: a fresh walking command, nothing else)."""

    fresh: bool = True
    command: LocomotionCommand | None = WALK_CMD
    estop: bool = False
    reset: bool = False
    fault: str | None = None
    link_lost: bool = False
    arm: bool = False


ARM = In(arm=True)
STALE = In(fresh=False)
NOTHING = In(fresh=False, command=None)
STOP_IN = In(command=STOP)

# How to bring a fresh machine into each mode.
SETUP: dict[Mode, list[In]] = {
    Mode.STAND: [In(fresh=False, arm=True)],
    Mode.WALK: [ARM],
    Mode.SAFE_STOP: [ARM, STALE],
    Mode.ESTOP: [In(estop=True)],
    Mode.FAULT: [In(fault="bus timeout"), In(fault=None)],  # latched, fault already cleared
}


def drive(machine: ModeMachine, inputs: list[In], t0: float = 0.0):
    decision = None
    for k, i in enumerate(inputs):
        decision = machine.update(
            t0 + 0.005 * k,
            i.fresh,
            i.command,
            i.estop,
            i.reset,
            i.fault,
            link_lost=i.link_lost,
            arm=i.arm,
        )
    return decision


def machine_in(mode: Mode, cfg: ModeConfig | None = None) -> ModeMachine:
    m = ModeMachine(cfg)
    drive(m, SETUP[mode])
    assert m.mode == mode
    return m


DISARMED_AFTER_ESTOP = "disarmed: reset after e-stop, waiting for arm"
DISARMED_AFTER_FAULT = "disarmed: reset after the fault cleared, waiting for arm"

TABLE = [
    # (from, input, to, reason of the mode after the tick); STAND here is armed
    (Mode.STAND, In(), Mode.WALK, "fresh command"),
    (Mode.STAND, STALE, Mode.STAND, "armed"),
    (Mode.STAND, NOTHING, Mode.STAND, "armed"),
    (Mode.STAND, STOP_IN, Mode.STAND, "armed"),
    (Mode.STAND, In(reset=True), Mode.WALK, "fresh command"),
    (Mode.WALK, In(), Mode.WALK, "fresh command"),
    (Mode.WALK, STALE, Mode.SAFE_STOP, "command stale"),
    (Mode.WALK, NOTHING, Mode.SAFE_STOP, "command stale"),
    (Mode.WALK, In(link_lost=True), Mode.SAFE_STOP, "link lost"),
    (Mode.WALK, STOP_IN, Mode.SAFE_STOP, "stop command"),
    (
        Mode.WALK,
        In(command=LocomotionCommand(math.nan, 0, 0)),
        Mode.SAFE_STOP,
        "command not finite",
    ),
    (Mode.WALK, In(estop=True), Mode.ESTOP, "e-stop"),
    (Mode.WALK, In(fault="servo 13 overload"), Mode.FAULT, "fault: servo 13 overload"),
    (Mode.SAFE_STOP, In(), Mode.WALK, "fresh command"),
    (Mode.SAFE_STOP, STALE, Mode.SAFE_STOP, "command stale"),
    (Mode.SAFE_STOP, STOP_IN, Mode.SAFE_STOP, "command stale"),
    (Mode.SAFE_STOP, In(estop=True), Mode.ESTOP, "e-stop"),
    (Mode.SAFE_STOP, In(fault="x"), Mode.FAULT, "fault: x"),
    (Mode.ESTOP, In(), Mode.ESTOP, "e-stop"),
    (Mode.ESTOP, STALE, Mode.ESTOP, "e-stop"),
    (Mode.ESTOP, In(reset=True), Mode.STAND, DISARMED_AFTER_ESTOP),
    (Mode.ESTOP, In(reset=True, arm=True), Mode.STAND, DISARMED_AFTER_ESTOP),
    (Mode.ESTOP, ARM, Mode.ESTOP, "e-stop"),
    (Mode.ESTOP, In(reset=True, estop=True), Mode.ESTOP, "e-stop"),
    (Mode.ESTOP, In(fault="x"), Mode.FAULT, "fault: x"),
    (Mode.FAULT, In(), Mode.FAULT, "fault: bus timeout"),
    (Mode.FAULT, In(estop=True), Mode.FAULT, "fault: bus timeout"),
    (Mode.FAULT, In(reset=True, fault="still there"), Mode.FAULT, "fault: bus timeout"),
    (Mode.FAULT, In(reset=True), Mode.STAND, DISARMED_AFTER_FAULT),
    (Mode.FAULT, In(reset=True, arm=True), Mode.STAND, DISARMED_AFTER_FAULT),
    (Mode.FAULT, ARM, Mode.FAULT, "fault: bus timeout"),
    (Mode.FAULT, In(reset=True, estop=True), Mode.ESTOP, "e-stop"),
]


@pytest.mark.parametrize(("start", "tick", "end", "reason"), TABLE)
def test_transition(start: Mode, tick: In, end: Mode, reason: str) -> None:
    m = machine_in(start)
    was_armed = m.armed
    d = drive(m, [tick], t0=10.0)
    assert (d.mode, d.reason) == (end, reason)
    assert (m.mode, m.reason) == (end, reason)
    assert (d.event is not None) == (start != end or m.armed != was_armed)


def test_starts_standing_disarmed_with_torque_on() -> None:
    m = ModeMachine()
    assert (m.mode, m.reason, m.armed) == (Mode.STAND, "disarmed: waiting for arm", False)
    d = drive(m, [NOTHING])
    assert (d.command_to_apply, d.torque_on, d.hold_position) == (STOP, True, False)


def test_disarmed_robot_ignores_fresh_walking_commands() -> None:
    m = ModeMachine()
    d = drive(m, [In()] * 100)
    assert (d.mode, d.reason, d.command_to_apply) == (Mode.STAND, "disarmed: waiting for arm", STOP)


def test_arming_lets_the_next_fresh_command_walk() -> None:
    m = ModeMachine()
    assert drive(m, [In(fresh=False, arm=True)]).reason == "armed"
    assert m.armed
    assert drive(m, [In()]).mode == Mode.WALK


def test_arming_is_an_event_without_a_mode_change() -> None:
    m = ModeMachine()
    d = drive(m, [In(fresh=False, arm=True)])
    assert d.event is not None
    assert (d.event.previous, d.event.mode, d.event.reason) == (Mode.STAND, Mode.STAND, "armed")


@pytest.mark.parametrize("latch", [Mode.ESTOP, Mode.FAULT])
def test_a_reset_disarms_so_a_reset_flood_never_walks(latch: Mode) -> None:
    m = machine_in(latch)
    d = drive(m, [In(reset=True)] * 200)
    assert (d.mode, m.armed) == (Mode.STAND, False)
    assert all(e.mode != Mode.WALK for e in m.events if e.t >= 10.0 or e.previous == latch)


def test_walk_passes_the_command_through() -> None:
    d = drive(ModeMachine(), [ARM])
    assert (d.command_to_apply, d.torque_on, d.hold_position) == (WALK_CMD, True, False)


@pytest.mark.parametrize("mode", [Mode.SAFE_STOP, Mode.STAND])
def test_stopped_modes_apply_the_stop_command_with_torque(mode: Mode) -> None:
    d = drive(machine_in(mode), [STALE])
    assert (d.command_to_apply, d.torque_on, d.hold_position) == (STOP, True, False)


def test_estop_holds_position_with_torque_by_default() -> None:
    d = drive(machine_in(Mode.ESTOP), [In()])
    assert (d.command_to_apply, d.torque_on, d.hold_position) == (STOP, True, True)


def test_estop_torque_off_policy() -> None:
    d = drive(machine_in(Mode.ESTOP, ModeConfig(estop_torque_off=True)), [In()])
    assert (d.torque_on, d.hold_position) == (False, True)


def test_fault_turns_torque_off() -> None:
    d = drive(ModeMachine(), [ARM, In(fault="x")])
    assert (d.command_to_apply, d.torque_on) == (STOP, False)


def test_estop_is_latched_until_reset_even_with_fresh_commands() -> None:
    m = machine_in(Mode.ESTOP)
    drive(m, [In()] * 100)
    assert m.mode == Mode.ESTOP


def test_walking_after_estop_needs_reset_then_arm_then_a_fresh_command() -> None:
    m = machine_in(Mode.ESTOP)
    assert drive(m, [In(reset=True)]).mode == Mode.STAND  # a reset alone does not walk
    assert drive(m, [In()]).mode == Mode.STAND  # nor does a fresh command after it
    assert drive(m, [In(fresh=False, arm=True)]).mode == Mode.STAND
    assert drive(m, [In()]).mode == Mode.WALK


def test_fault_is_latched_after_it_clears_until_reset() -> None:
    m = ModeMachine()
    drive(m, [ARM, In(fault="overload")] + [In()] * 50)
    assert m.mode == Mode.FAULT
    assert drive(m, [In(reset=True)]).mode == Mode.STAND


def test_safe_stop_resumes_walk_on_fresh_commands() -> None:
    m = machine_in(Mode.SAFE_STOP)
    assert drive(m, [In()]).mode == Mode.WALK


@pytest.mark.parametrize(
    ("cause", "tick"),
    [
        ("command_stale", STALE),
        ("link_lost", In(link_lost=True)),
        ("stop_command", STOP_IN),
        ("command_not_finite", In(command=LocomotionCommand(math.nan, 0, 0))),
    ],
)
def test_a_safe_stop_cause_configured_arm_disarms_until_an_arm(cause: str, tick: In) -> None:
    cfg = ModeConfig(recovery=SafeStopRecovery(**{cause: "arm"}))
    m = machine_in(Mode.WALK, cfg)
    d = drive(m, [tick])
    assert (d.mode, m.armed) == (Mode.SAFE_STOP, False)
    assert d.reason == f"disarmed: {cause.replace('_', ' ')}, waiting for arm"
    assert drive(m, [In()] * 50).mode == Mode.SAFE_STOP
    assert drive(m, [ARM]).mode == Mode.WALK


def test_safe_stop_causes_recover_automatically_by_default() -> None:
    cfg = SafeStopRecovery()
    assert {cfg.for_cause(c) for c in ("command stale", "link lost", "stop command")} == {"auto"}


def test_mode_changes_are_recorded_as_events_with_times_and_reasons() -> None:
    m = ModeMachine()
    drive(m, [ARM, In(), STALE, STALE, In(), In(estop=True), In(reset=True)])
    assert [(e.t, e.previous, e.mode, e.reason) for e in m.events] == [
        (0.0, Mode.STAND, Mode.WALK, "fresh command"),
        (0.01, Mode.WALK, Mode.SAFE_STOP, "command stale"),
        (0.02, Mode.SAFE_STOP, Mode.WALK, "fresh command"),
        (0.025, Mode.WALK, Mode.ESTOP, "e-stop"),
        (0.03, Mode.ESTOP, Mode.STAND, DISARMED_AFTER_ESTOP),
    ]


def test_event_history_is_bounded() -> None:
    m = ModeMachine(ModeConfig(history=3))
    drive(m, [ARM, STALE] * 10)
    assert len(m.events) == 3


def test_time_in_mode_counts_from_the_last_change() -> None:
    m = ModeMachine()
    m.update(1.0, True, WALK_CMD, False, False, None, arm=True)
    m.update(1.5, True, WALK_CMD, False, False, None)
    assert m.time_in_mode(2.0) == pytest.approx(1.0)


def test_freshness_uses_cmd_timeout_inclusive() -> None:
    m = ModeMachine(ModeConfig(cmd_timeout=0.25))
    assert m.is_fresh(10.25, 10.0)
    assert not m.is_fresh(10.2501, 10.0)
    assert not m.is_fresh(10.0, None)


def test_mode_config_defaults() -> None:
    cfg = ModeConfig()
    assert (cfg.cmd_timeout, cfg.estop_torque_off) == (0.25, False)


def test_mode_config_out_of_range_names_key_and_range() -> None:
    with pytest.raises(
        ConfigError,
        match=r"onboard.yaml: modes.cmd_timeout: 9.0 is out of range; allowed \[0.01, 5.0\]",
    ):
        load_section({"cmd_timeout": 9.0}, ModeConfig, "onboard.yaml", "modes")


def test_mode_config_wrong_type_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"modes\.estop_torque_off: must be true or false"):
        load_section({"estop_torque_off": "yes"}, ModeConfig, "onboard.yaml", "modes")


def test_recovery_config_refuses_an_unknown_choice() -> None:
    with pytest.raises(ConfigError, match=r"modes\.recovery\.link_lost.*auto.*arm"):
        load_section({"recovery": {"link_lost": "never"}}, ModeConfig, "onboard.yaml", "modes")


def test_a_stop_command_with_a_cause_names_it_in_the_reason() -> None:
    m = ModeMachine()
    drive(m, [ARM])
    d = m.update(1.0, True, STOP, False, False, None, stop_detail="mocap frozen")
    assert (d.mode, d.reason) == (Mode.SAFE_STOP, "stop command: mocap frozen")


def test_the_stop_command_recovery_applies_whatever_cause_it_gives() -> None:
    m = ModeMachine(ModeConfig(recovery=SafeStopRecovery(stop_command="arm")))
    drive(m, [ARM])
    d = m.update(1.0, True, STOP, False, False, None, stop_detail="corridor")
    assert (d.mode, m.armed) == (Mode.SAFE_STOP, False)
    assert d.reason == "disarmed: stop command: corridor, waiting for arm"
