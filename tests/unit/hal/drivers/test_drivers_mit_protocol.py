"""MIT-mode packing: round trips within one quantisation step, saturation, frame arithmetic."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal.drivers.mit_protocol import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    MOTOR_MODELS,
    ZERO_POSITION,
    MitCommand,
    MitReply,
    bus_load,
    frame_bits_worst_case,
    pack_command,
    pack_reply,
    unpack_command,
    unpack_reply,
)

AK80 = MOTOR_MODELS["AK80-6_V2"]
models = st.sampled_from(sorted(MOTOR_MODELS))


def step(span: float, bits: int) -> float:
    return span / ((1 << bits) - 1)


def test_special_frames_are_the_mit_constants():
    assert ENTER_MOTOR_MODE.hex() == "fffffffffffffffc"
    assert EXIT_MOTOR_MODE.hex() == "fffffffffffffffd"
    assert ZERO_POSITION.hex() == "fffffffffffffffe"


def test_zero_command_packs_to_the_midpoints():
    frame = pack_command(MitCommand(0.0, 0.0, 0.0, 0.0, 0.0), AK80)
    # position 0x7FFF, velocity 0x7FF, kp 0, kd 0, torque 0x7FF
    assert frame.hex() == "7fff7ff000000" + "7ff"


@given(models, st.data())
def test_command_round_trips_within_one_step(name, data):
    m = MOTOR_MODELS[name]
    cmd = MitCommand(
        data.draw(st.floats(-m.p_max, m.p_max)),
        data.draw(st.floats(-m.v_max, m.v_max)),
        data.draw(st.floats(0.0, m.kp_max)),
        data.draw(st.floats(0.0, m.kd_max)),
        data.draw(st.floats(-m.t_max, m.t_max)),
    )
    back = unpack_command(pack_command(cmd, m), m)
    assert abs(back.position - cmd.position) <= step(2 * m.p_max, 16) + 1e-9
    assert abs(back.velocity - cmd.velocity) <= step(2 * m.v_max, 12) + 1e-9
    assert abs(back.kp - cmd.kp) <= step(m.kp_max, 12) + 1e-9
    assert abs(back.kd - cmd.kd) <= step(m.kd_max, 12) + 1e-9
    assert abs(back.torque - cmd.torque) <= step(2 * m.t_max, 12) + 1e-9


@given(models, st.integers(0, 255), st.data())
def test_reply_round_trips_within_one_step(name, motor_id, data):
    m = MOTOR_MODELS[name]
    reply = MitReply(
        motor_id,
        data.draw(st.floats(-m.p_max, m.p_max)),
        data.draw(st.floats(-m.v_max, m.v_max)),
        data.draw(st.floats(-m.t_max, m.t_max)),
    )
    frame = pack_reply(reply, m)
    back = unpack_reply(frame, m)
    assert len(frame) == 6
    assert back.motor_id == motor_id
    assert abs(back.position - reply.position) <= step(2 * m.p_max, 16) + 1e-9
    assert abs(back.velocity - reply.velocity) <= step(2 * m.v_max, 12) + 1e-9
    assert abs(back.torque - reply.torque) <= step(2 * m.t_max, 12) + 1e-9


@given(st.floats(allow_nan=False, allow_infinity=True))
def test_out_of_range_position_saturates_at_the_model_range(x):
    back = unpack_command(pack_command(MitCommand(x), AK80), AK80)
    assert -AK80.p_max <= back.position <= AK80.p_max


def test_short_reply_is_refused():
    with pytest.raises(ValueError, match="at least 6"):
        unpack_reply(b"\x01\x02\x03", AK80)


def test_worst_case_frame_lengths_include_stuff_bits():
    assert frame_bits_worst_case(8) == 135
    assert frame_bits_worst_case(6) == 115


def test_nineteen_motors_at_200_hz_nearly_fill_one_megabit_bus():
    load = bus_load({8: 19 * 200, 6: 19 * 200}, 1_000_000)
    assert load == pytest.approx(0.95)
