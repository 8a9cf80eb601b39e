"""The onboard soft start on the simulated robot: stand pose first, gait commands only after."""

from __future__ import annotations

import numpy as np

from onboard.stand_ramp import StandRampConfig
from wire.protocol import Mode


def test_gait_commands_wait_until_the_stand_pose_is_reached(harness) -> None:
    h = harness(stand_up=False, stand=StandRampConfig(ramp_s=1.0))
    assert not h.svc.stand_ramp.done()
    h.walk(100, 0.06, 0.06)  # 0.5 s of fresh commands during the ramp
    assert h.svc.modes.mode is Mode.STAND
    while not h.svc.stand_ramp.done():
        h.tick()
    h.walk(20, 0.06, 0.06)
    assert h.svc.modes.mode is Mode.WALK


def test_the_soft_start_moves_no_joint_faster_than_its_rate_limit(harness, robot) -> None:
    h = harness(stand_up=False, stand=StandRampConfig(ramp_s=0.5))
    step = robot.max_speed * h.svc.cfg.period
    previous = h.driver.last_target
    while not h.svc.stand_ramp.done():
        h.tick()
        sent = h.driver.last_target
        assert np.all(np.abs(sent - previous) <= step + 1e-12)
        previous = sent
    assert h.driver.counters.rate == 0  # the blend itself stayed within the rate limits
