"""What people see: the progress line (in place on a terminal, rate-limited plain lines
otherwise), times and bars, and tables with units."""

from __future__ import annotations

import io

from hypothesis import given
from hypothesis import strategies as st

from salamander.progress import (
    Progress,
    bar_text,
    clock_text,
    eta_text,
    fmt_value,
    table,
    tracking_rows,
)


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_on_a_terminal_the_line_is_redrawn_in_place_and_ended_on_close() -> None:
    out, clock = io.StringIO(), Clock()
    p = Progress(out, tty=True, now=clock)
    p.update("a")
    clock.t = 1.0
    p.update("b")
    p.close()
    assert out.getvalue() == "\r\x1b[2Ka\r\x1b[2Kb\n"


def test_without_a_terminal_plain_lines_come_at_most_once_per_interval() -> None:
    out, clock = io.StringIO(), Clock()
    p = Progress(out, tty=False, plain_every_s=5.0, now=clock)
    for t in (0.0, 1.0, 4.9, 5.0, 6.0, 10.5):
        clock.t = t
        p.update(f"t={t}")
    p.close()
    assert out.getvalue().splitlines() == ["t=0.0", "t=5.0", "t=10.5"]


def test_a_forced_update_is_shown_even_when_not_due() -> None:
    out, clock = io.StringIO(), Clock()
    p = Progress(out, tty=False, now=clock)
    p.update("first")
    assert not p.due()
    assert p.update("last", force=True)
    assert out.getvalue().splitlines() == ["first", "last"]


@given(st.floats(0.0, 1e6, allow_nan=False))
def test_clock_text_reads_back_to_the_rounded_seconds(seconds: float) -> None:
    parts = [int(x) for x in clock_text(seconds).split(":")]
    total = (
        parts[0] * 60 + parts[1] if len(parts) == 2 else parts[0] * 3600 + parts[1] * 60 + parts[2]
    )
    assert total == round(seconds)


@given(st.floats(-1.0, 2.0, allow_nan=False))
def test_the_bar_has_a_fixed_width_and_clips(fraction: float) -> None:
    text = bar_text(fraction, 20)
    assert len(text) == 22 and text[0] == "[" and text[-1] == "]"
    assert text.count("#") == round(min(max(fraction, 0.0), 1.0) * 20)


def test_eta_extrapolates_the_rate_so_far() -> None:
    assert eta_text(25, 100, 60.0) == "3:00"
    assert eta_text(0, 100, 60.0) == "?"


def test_values_carry_their_units_and_none_is_a_dash() -> None:
    assert fmt_value(2.345, "cm") == "2.3 cm"
    assert fmt_value(0.10567, "m/s") == "0.106 m/s"
    assert fmt_value(None, "s") == "-"
    assert fmt_value(True, "") == "yes"


def test_tracking_rows_convert_metres_to_centimetres_and_give_the_mean_speed() -> None:
    rows = dict((label, (v, u)) for label, v, u in tracking_rows(
        {"completed": True, "rms_cross_track_m": 0.026308, "max_cross_track_m": 0.05,
         "mean_cross_track_m": -0.01, "duration_s": 30.0, "path_length_m": 3.0, "wall_s": 31.0}
    ))  # fmt: skip
    assert rows["cross-track RMS"][1] == "cm" and abs(rows["cross-track RMS"][0] - 2.6308) < 1e-9
    assert rows["mean speed"] == (0.1, "m/s")
    text = table([("cross-track RMS", 2.6308, "cm")], "title")
    assert text == "title\n  cross-track RMS  2.6 cm"


def test_eta_waits_for_one_percent_before_extrapolating() -> None:
    assert eta_text(0.5, 100, 1.0) == "?"
    assert eta_text(1, 100, 1.0) == "1:39"


def test_a_value_that_rounds_to_zero_has_no_sign() -> None:
    assert fmt_value(-0.0001, "rad/s") == "0.000 rad/s"
