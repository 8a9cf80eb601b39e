"""The ``sim`` mocap source: MocapPose messages from zenoh (the onboard simulator's mock stream).

Subscribes to ``mocap_key(robot_id, body)`` through :class:`wire.link.Link`, validates each
message (:class:`~wire.protocol.MessageValidator`: decode, age, sequence) and pushes it as a
:class:`~offboard.mocap.base.MocapSample`: ``t_capture`` is the sender's capture time (s, wall
clock), ``t_receive`` the local monotonic clock, as fusion expects.

The mocap server's clock is a clock of its own: a message's age is its delay beyond the fastest
delivery of the last ``clock.window`` messages (:class:`~wire.protocol.clock_offset.ArrivalOffset`),
so the server and this host need not agree on the time; a step of that minimum beyond
``clock.max_jump_s`` is counted (``clock_jumps``) and logged.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from offboard.mocap.base import MocapSample, PushSource, TrunkOffset
from wire.link import Link, LinkConfig
from wire.protocol import (
    MessageValidator,
    MocapPose,
    ProtocolError,
    ValidatorConfig,
    decode_header,
    mocap_key,
)
from wire.protocol.clock_offset import ArrivalOffset, ClockSyncConfig, OffsetEstimate

log = logging.getLogger(__name__)


def _arrival_clock() -> ClockSyncConfig:
    # 100 Hz mocap: a second of messages, so one slow delivery cannot move the minimum.
    return ClockSyncConfig(window=100)


@dataclass(frozen=True)
class SimSourceConfig:
    """Robot id and body of the stream (key ``salamander/<robot_id>/mocap/<body>``), validation.

    ``robot_id`` None: the offboard's own robot id (``--robot-id`` or robot.yaml's).
    """

    robot_id: str | None = None
    body: str = "trunk"
    trunk_offset: TrunkOffset | None = None
    # Mocap frames may carry the mock's latency; their send stamp is what the age check sees.
    validator: ValidatorConfig = field(default_factory=ValidatorConfig)
    clock: ClockSyncConfig = field(default_factory=_arrival_clock)
    # Used only when the source opens its own zenoh session (no link given).
    connect: list[str] = field(default_factory=list)


class SimSource(PushSource):
    """MocapPose samples from zenoh; uses the caller's :class:`Link` or opens its own."""

    config_class = SimSourceConfig
    # The stream is the simulated trunk frame itself: no rigid-body offset to apply.
    rigid_body = False

    def __init__(
        self,
        config: SimSourceConfig | None = None,
        link: Link | None = None,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        from offboard.mocap.base import PushConfig

        self.sim_config = config or SimSourceConfig()
        if self.sim_config.robot_id is None:
            raise ValueError("SimSourceConfig.robot_id is None: give the robot id of the stream")
        super().__init__(PushConfig(self.sim_config.body, self.sim_config.trunk_offset))
        self.key = mocap_key(self.sim_config.robot_id, self.sim_config.body)
        self.arrival = ArrivalOffset(self.sim_config.clock)
        self.validator = MessageValidator(
            MocapPose, self.sim_config.validator, clock=self._sender_clock
        )
        self._link = link
        self._own_link: Link | None = None
        self._subscribed = False
        self._monotonic = monotonic
        self._lock = threading.Lock()

    def _start(self) -> None:
        if self._link is None:
            self._own_link = Link(LinkConfig(connect=list(self.sim_config.connect)))
            self._link = self._own_link
        if not self._subscribed:
            self._link.subscribe(self.key, self._on_message)
            self._subscribed = True

    def _stop(self) -> None:
        if self._own_link is not None:
            self._own_link.close()
            self._own_link = None
            self._link = None
            self._subscribed = False

    @property
    def clock_jumps(self) -> int:
        """Steps of the mocap clock seen so far."""
        return self.arrival.jumps

    def _sender_clock(self, _session: int) -> OffsetEstimate | None:
        return self.arrival.estimate()

    def _observe_clock(self, payload: bytes, now_ns: int) -> None:
        try:
            _, header, _ = decode_header(payload)
        except ProtocolError:
            return  # the validator counts it
        jump = self.arrival.add(header.stamp_ns, now_ns)
        if jump is not None:
            log.error(
                "mocap %s: the server clock stepped by %+.6f s (beyond %s s); ages now use "
                "the new clock",
                self.key,
                jump / 1e9,
                self.sim_config.clock.max_jump_s,
            )

    def _on_message(self, _key: str, payload: bytes) -> None:
        t_receive = self._monotonic()
        now_ns = time.time_ns()
        try:
            with self._lock:  # the validator's sequence state is not thread-safe
                self._observe_clock(payload, now_ns)
                msg = self.validator.accept(payload, now_ns)
        except ProtocolError:
            self._count_malformed()
            return
        self.push(sample_from_message(msg, self.body, t_receive))


def sample_from_message(msg: MocapPose, body: str, t_receive: float) -> MocapSample:
    """The MocapSample of a decoded MocapPose (stored under ``body``, the subscribed name)."""
    t_capture = msg.capture_ns / 1e9
    if not msg.tracked:
        return MocapSample.untracked(body, t_capture, t_receive)
    return MocapSample(
        body,
        t_capture,
        t_receive,
        np.array(msg.position, dtype=float),
        np.array(msg.quaternion, dtype=float),
    )
