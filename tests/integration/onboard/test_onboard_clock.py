"""Loop clocks: lockstep advances one period per tick; real time keeps absolute deadlines."""

from __future__ import annotations

import pytest

from wire import clock as clock_mod
from wire.clock import LockstepClock, RealClock


class FakeTime:
    """perf_counter and a sleeping Event on a fake time line (a unit test of RealClock alone)."""

    def __init__(self) -> None:
        self.t = 100.0
        self.sleeps: list[float] = []

    def perf_counter(self) -> float:
        return self.t

    def is_set(self) -> bool:
        return False

    def wait(self, delay: float) -> bool:
        self.sleeps.append(delay)
        self.t += delay + 1e-12  # a real sleep never returns before its deadline
        return False


@pytest.fixture
def fake(monkeypatch) -> FakeTime:
    ft = FakeTime()
    monkeypatch.setattr(clock_mod.time, "perf_counter", ft.perf_counter)
    return ft


def real_clock(fake: FakeTime, period: float = 0.005) -> RealClock:
    c = RealClock(period)
    c._wake = fake  # type: ignore[assignment]
    c.start()
    return c


def test_lockstep_clock_advances_exactly_one_period_per_tick() -> None:
    c = LockstepClock(0.005)
    c.start()
    assert [c.tick() for _ in range(4)] == [0.0, 0.005, 0.01, 0.015]
    assert c.now() == 0.015 and c.overruns == 0


def test_real_clock_deadlines_do_not_drift_with_the_work_done(fake) -> None:
    c = real_clock(fake)
    ticks = []
    for k in range(200):
        ticks.append(c.tick())
        fake.t += 0.001 + 0.0015 * (k % 3)  # uneven work inside the period
    assert ticks[-1] == pytest.approx(199 * 0.005)
    assert c.overruns == 0


def test_real_clock_counts_an_overrun_when_the_body_runs_past_the_deadline(fake) -> None:
    c = real_clock(fake)
    c.tick()
    fake.t += 0.007  # 2 ms past tick 1's deadline
    t1 = c.tick()
    assert c.overruns == 1 and c.skipped == 0
    assert t1 == pytest.approx(0.007)  # late tick runs at once
    assert c.tick() == pytest.approx(0.010)  # and the next deadline is still k * period


def test_real_clock_skips_ahead_when_far_behind(fake) -> None:
    c = real_clock(fake)
    c.tick()
    fake.t += 0.1  # 20 periods
    c.tick()
    assert c.overruns == 1 and c.skipped >= 19
    assert c.tick() == pytest.approx(0.105)


def test_clocks_refuse_a_non_positive_period() -> None:
    with pytest.raises(ValueError, match="positive"):
        RealClock(0.0)
    with pytest.raises(ValueError, match="positive"):
        LockstepClock(-1.0)
