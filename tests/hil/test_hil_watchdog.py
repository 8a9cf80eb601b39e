"""The onboard watchdog against a real offboard that dies (SIGKILL) or freezes (SIGSTOP).

Over five trials each, the onboard is in SAFE_STOP once the last accepted command is older than
``cmd_timeout`` (+ 2 loop periods, measured on the onboard's own ``last_cmd_age_s``), the trunk
stops within one gait cycle after, and every trial's fresh offboard (a restart) resumes WALK once
the old lease has expired.
"""

from __future__ import annotations

import signal
import time

import pytest

from tests.hil.rig import (
    CMD_TIMEOUT_S,
    RATE_HZ,
    STATE_PERIOD_S,
    Rig,
    displacement_m,
    gait_cycle_s,
    kill_group,
)
from wire.protocol import Mode

pytestmark = pytest.mark.hil

TRIALS = 5
WALK_S = 1.0  # walking time before each kill
STILL_WINDOW_S = 0.5  # trunk displacement measured over this window, one gait cycle after
STILL_MAX_M = 0.005
# Wall-clock bound from the signal to the first SAFE_STOP state seen by the test: the watchdog
# bound plus one state period, with slack for scheduling on a loaded CI machine.
WALL_SLACK_S = 0.5


def _trial(rig: Rig, sig: int) -> dict[str, float]:
    offboard = rig.start_offboard()
    t_start = time.monotonic()
    walk_rx, _ = rig.wait_state(lambda s: s.mode == Mode.WALK, t_start, timeout=30.0)
    time.sleep(WALK_S)
    t_kill = kill_group(offboard, sig)
    rx, state = rig.wait_mode(Mode.SAFE_STOP, t_kill, timeout=5.0)
    cycle = gait_cycle_s()
    time.sleep(cycle + STILL_WINDOW_S + 0.1)
    still = rig.stream.poses_between(rx + cycle, rx + cycle + STILL_WINDOW_S)
    # A frozen process must go before the next trial starts (teardown would get it otherwise).
    kill_group(offboard, signal.SIGKILL)
    offboard.stop(timeout=5.0)
    return {
        "age_at_safe_stop_s": state.last_cmd_age_s if state.last_cmd_age_s is not None else -1.0,
        "reason": state.mode_reason,
        "wall_s": rx - t_kill,
        "still_m": displacement_m(still),
        "poses": len(still),
        "resume_s": walk_rx - t_start,
    }


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP], ids=["sigkill", "sigstop"])
def test_a_dead_or_frozen_offboard_puts_the_onboard_in_safe_stop_and_the_trunk_stops(
    rig: Rig, sig: int
) -> None:
    rig.start_onboard()
    trials = [_trial(rig, sig) for _ in range(TRIALS)]
    bound = CMD_TIMEOUT_S + 2.0 / RATE_HZ
    for tr in trials:
        print(tr)  # shown with -s / -rP: the measured figures behind the asserts
    for i, tr in enumerate(trials):
        # The first SAFE_STOP state is published up to one state period after the transition.
        assert 0.0 < tr["age_at_safe_stop_s"] - STATE_PERIOD_S <= bound, (i, tr)
        assert tr["reason"] in ("command stale", "link lost"), (i, tr)
        assert tr["wall_s"] <= bound + STATE_PERIOD_S + WALL_SLACK_S, (i, tr)
        assert tr["poses"] > 10, (i, tr)
        assert tr["still_m"] <= STILL_MAX_M, (i, tr)
