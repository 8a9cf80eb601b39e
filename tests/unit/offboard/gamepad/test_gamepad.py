"""Gamepad teleop: recorded evdev event sequences through the mapping (deadman, e-stop, axes),
the event decoder, and mapping-file errors that name the file and the key."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from offboard.gamepad.evdev import EventSource, unpack_all
from offboard.gamepad.mapping import GamepadTeleop, load_gamepad_map, normalise
from tests.unit.offboard.gamepad.capture import (
    ABS_RX,
    ABS_X,
    ABS_Y,
    BTN_EAST,
    BTN_SELECT,
    BTN_START,
    BTN_TL,
    EV_ABS,
    EV_KEY,
    record,
)
from typedconfig import ConfigError

STRIDE_MIN, STRIDE_MAX, SPINE_MAX = -0.08, 0.08, 0.3


def pad() -> GamepadTeleop:
    return GamepadTeleop(load_gamepad_map(), STRIDE_MIN, STRIDE_MAX, SPINE_MAX)


def test_full_stick_forward_walks_at_the_stride_limit_only_while_the_deadman_is_held() -> None:
    p = pad()
    p.feed(unpack_all(record((1.0, EV_ABS, ABS_Y, -32768))))  # stick fully up
    assert p.stopped and (p.left, p.right) == (0.0, 0.0)
    p.feed(unpack_all(record((1.1, EV_KEY, BTN_TL, 1))))
    assert not p.stopped
    assert p.left == pytest.approx(STRIDE_MAX) and p.right == pytest.approx(STRIDE_MAX)
    p.feed(unpack_all(record((1.2, EV_KEY, BTN_TL, 0))))  # released -> STOP
    assert p.stopped and (p.left, p.right, p.spine) == (0.0, 0.0, 0.0)


def test_stick_right_turns_right_with_the_left_stride_longer() -> None:
    p = pad()
    p.feed(
        unpack_all(
            record(
                (0.0, EV_KEY, BTN_TL, 1), (0.1, EV_ABS, ABS_Y, -16384), (0.2, EV_ABS, ABS_X, 32767)
            )
        )
    )
    assert p.left > p.right
    assert STRIDE_MIN <= p.right < p.left <= STRIDE_MAX


def test_the_right_stick_sets_the_spine_up_to_its_limit() -> None:
    p = pad()
    p.feed(unpack_all(record((0.0, EV_KEY, BTN_TL, 1), (0.1, EV_ABS, ABS_RX, -32768))))
    assert p.spine == pytest.approx(-SPINE_MAX)


def test_a_centred_stick_inside_the_dead_zone_commands_nothing() -> None:
    p = pad()
    p.feed(
        unpack_all(
            record(
                (0.0, EV_KEY, BTN_TL, 1), (0.1, EV_ABS, ABS_Y, -2000), (0.1, EV_ABS, ABS_X, 1500)
            )
        )
    )
    assert (p.left, p.right) == (0.0, 0.0)
    assert not p.stopped  # held deadman, stick at rest: zero strides, not a STOP


def test_the_estop_button_requests_an_estop_once_per_press() -> None:
    p = pad()
    events = unpack_all(
        record(
            (0.0, EV_KEY, BTN_EAST, 1),
            (0.05, EV_KEY, BTN_EAST, 2),  # auto-repeat while held
            (0.3, EV_KEY, BTN_EAST, 0),
            (0.5, EV_KEY, BTN_SELECT, 1),
            (0.6, EV_KEY, BTN_START, 1),
        )
    )
    assert p.feed(events) == ["estop", "reset", "arm"]


def test_a_capture_file_is_replayed_at_its_recorded_pace(tmp_path: Path) -> None:
    f = tmp_path / "pad.events"
    f.write_bytes(record((100.0, EV_KEY, BTN_TL, 1), (100.5, EV_KEY, BTN_TL, 0)))
    now = [0.0]

    def clock() -> float:
        return now[0]

    src = EventSource(str(f), now=clock)
    first = src.read_until(0.1)
    assert [(e.code, e.value) for e in first if e.type == EV_KEY] == [(BTN_TL, 1)]
    now[0] = 0.2
    assert [e for e in src.read_until(0.3) if e.type == EV_KEY] == []
    now[0] = 0.4
    assert [(e.code, e.value) for e in src.read_until(0.6) if e.type == EV_KEY] == [(BTN_TL, 0)]
    assert src.ended
    src.close()


@given(
    st.lists(
        st.tuples(
            st.integers(0, 2**31 - 1),
            st.integers(0, 999999),
            st.integers(0, 0xFFFF),
            st.integers(0, 0xFFFF),
            st.integers(-(2**31), 2**31 - 1),
        ),
        max_size=20,
    ),
    st.binary(max_size=23),
)
def test_the_decoder_reads_whole_records_and_ignores_a_partial_tail(events, tail) -> None:
    data = b"".join(struct.pack("@llHHi", *e) for e in events) + tail
    out = unpack_all(data)
    assert [(int(e.t), e.type, e.code, e.value) for e in out] == [
        (s, t, c, v) for s, _, t, c, v in events
    ]


@given(st.integers(-40000, 40000), st.floats(0.0, 0.89))
def test_normalised_axes_stay_in_range_and_vanish_in_the_dead_zone(raw, dz) -> None:
    x = normalise(raw, -32768, 32767, dz)
    assert -1.0 <= x <= 1.0
    centre = (raw + 0.5) / 32767.5
    if abs(centre) <= dz:
        assert x == 0.0


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "map.yaml"
    p.write_text(text)
    return p


def test_an_unknown_axis_code_names_the_file_and_key(tmp_path: Path) -> None:
    base = Path(load_gamepad_map().source).read_text()
    p = _write(tmp_path, base.replace("code: ABS_RX", "code: ABS_NOPE"))
    with pytest.raises(ConfigError, match=r"map\.yaml.*axes\.spine\.code.*ABS_NOPE.*not an axis"):
        load_gamepad_map(p)


def test_one_button_for_two_roles_is_refused(tmp_path: Path) -> None:
    base = Path(load_gamepad_map().source).read_text()
    p = _write(tmp_path, base.replace("estop: BTN_EAST", "estop: BTN_TL"))
    with pytest.raises(ConfigError, match=r"buttons\.estop.*BTN_TL is already the deadman button"):
        load_gamepad_map(p)


def test_an_unknown_key_in_the_mapping_is_refused(tmp_path: Path) -> None:
    base = Path(load_gamepad_map().source).read_text()
    p = _write(tmp_path, base.replace("deadzone: 0.12, scale: 0.5", "deadzone: 0.12, sacle: 0.5"))
    with pytest.raises(ConfigError, match=r"axes\.turn\.sacle.*unknown key"):
        load_gamepad_map(p)


def test_an_empty_axis_range_is_refused(tmp_path: Path) -> None:
    base = Path(load_gamepad_map().source).read_text()
    p = _write(tmp_path, base.replace("{code: ABS_RX, min: -32768", "{code: ABS_RX, min: 32767"))
    with pytest.raises(ConfigError, match=r"axes\.spine.*min \(32767\) must be below max"):
        load_gamepad_map(p)
