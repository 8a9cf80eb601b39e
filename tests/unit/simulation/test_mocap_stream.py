"""The simulated mocap stream publishes the true pose at its rate, late by its latency."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from hal.types import Pose
from onboard.service import ServiceOutputs
from simulation.mocap_stream import MocapStream, MocapStreamConfig
from wire.protocol import MocapPose

PERIOD = 0.005  # the onboard loop's 200 Hz


class World:
    """A trunk moving along x at 0.1 m/s, and what the stream gave the service."""

    def __init__(self) -> None:
        self.t = 0.0
        self.keys: list[str] = []
        self.sent: list[MocapPose] = []
        self.records: list[tuple[str, dict[str, Any]]] = []

    def pose(self) -> Pose:
        return Pose(self.t, np.array([0.1 * self.t, 0.0, 0.12]), np.array([1.0, 0.0, 0.0, 0.0]))

    def outputs(self) -> ServiceOutputs:
        def publisher(key: str) -> Any:
            self.keys.append(key)
            return key

        return ServiceOutputs(
            robot_id="r1",
            publisher=publisher,
            send=lambda _publish, msg: self.sent.append(msg),
            record=lambda channel, rec: self.records.append((channel, rec)),
            wall_ns=lambda: round(self.t * 1e9) + 10**18,
        )

    def run(self, stream: MocapStream, seconds: float) -> None:
        for _ in range(round(seconds / PERIOD)):
            self.t += PERIOD
            stream.tick(self.t)


def started(cfg: MocapStreamConfig) -> tuple[World, MocapStream]:
    world = World()
    stream = MocapStream(cfg, world.pose)
    stream.start(world.outputs())
    return world, stream


def test_it_declares_the_documented_key_of_its_body() -> None:
    world, _ = started(MocapStreamConfig(body="pelvis"))
    assert world.keys == ["salamander/r1/mocap/pelvis"]


def test_one_second_gives_rate_hz_frames_of_the_true_pose() -> None:
    world, stream = started(MocapStreamConfig(rate_hz=50.0))
    world.run(stream, 1.0)
    assert 50 <= len(world.sent) <= 51  # the first frame is taken at the first tick
    last = world.sent[-1]
    assert last.tracked and last.body == "trunk"
    assert last.position[0] == pytest.approx(0.1 * world.t, abs=1e-3)


def test_a_frame_arrives_latency_s_after_its_capture_stamped_at_the_capture() -> None:
    world, stream = started(MocapStreamConfig(latency_s=0.05))
    world.run(stream, 0.045)
    assert world.sent == []
    world.run(stream, 0.01)
    first = world.sent[0]
    wall_now = round(world.t * 1e9) + 10**18
    assert wall_now - first.capture_ns == pytest.approx(0.05e9, abs=PERIOD * 1e9)


def test_untracked_frames_repeat_the_last_tracked_pose() -> None:
    world, stream = started(MocapStreamConfig(dropout_prob=1.0))
    world.run(stream, 0.1)
    assert world.sent and not any(m.tracked for m in world.sent)
    assert all(tuple(m.position) == (0.0, 0.0, 0.0) for m in world.sent)


def test_every_frame_sent_is_recorded_as_pose_with_its_simulated_capture_time() -> None:
    world, stream = started(MocapStreamConfig())
    world.run(stream, 0.2)
    poses = [rec for channel, rec in world.records if channel == "/pose"]
    assert len(poses) == len(world.sent) >= 20
    assert poses[-1]["position"] == tuple(world.sent[-1].position)
    assert 0.0 <= poses[-1]["t_sim"] <= world.t


def test_a_tick_before_start_says_how_to_attach_it() -> None:
    stream = MocapStream(MocapStreamConfig(), World().pose)
    with pytest.raises(RuntimeError, match="attach it to a started service"):
        stream.tick(0.0)
