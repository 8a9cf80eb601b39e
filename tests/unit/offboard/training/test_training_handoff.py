"""Lanes and the polling hand-off: work runs once per round, results in order, errors raised."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from offboard.training import handoff
from offboard.training.handoff import Lanes


def test_each_lane_runs_once_per_round_and_results_come_in_lane_order():
    calls = [0, 0, 0]

    def work(k: int):
        def run() -> tuple[int, int, str]:
            calls[k] += 1
            return k, calls[k], threading.current_thread().name

        return run

    lanes = Lanes([work(k) for k in range(3)], name="t")
    try:
        for round_ in (1, 2, 3):
            lanes.start()
            got = lanes.wait()
            assert [(k, n) for k, n, _ in got] == [(0, round_), (1, round_), (2, round_)]
        # Each lane runs on its own thread, or on the caller's when it got there first.
        for k, (_, _, thread) in enumerate(got):
            assert thread in (f"t-{k}", threading.current_thread().name)
    finally:
        lanes.close()


def test_a_failing_lane_is_raised_once_every_lane_has_finished():
    finished = []

    def slow() -> str:
        time.sleep(0.05)
        finished.append("slow")
        return "slow"

    def broken() -> str:
        raise ValueError("lane broke")

    lanes = Lanes([broken, slow])
    try:
        lanes.start()
        with pytest.raises(ValueError, match="lane broke"):
            lanes.wait()
        assert finished == ["slow"]
    finally:
        lanes.close()


def test_lanes_run_while_the_caller_does_other_work_between_start_and_wait():
    ran_on = []
    lanes = Lanes([lambda: ran_on.append(threading.current_thread().name)], name="bg")
    try:
        lanes.start()
        deadline = time.monotonic() + 5.0
        while not ran_on and time.monotonic() < deadline:
            time.sleep(0.001)  # the caller busy elsewhere (a learner's update)
        assert ran_on == ["bg-0"]
        lanes.wait()
        assert ran_on == ["bg-0"]  # not run a second time
    finally:
        lanes.close()


def test_wait_without_start_and_start_without_wait_are_refused():
    lanes = Lanes([lambda: 1])
    try:
        with pytest.raises(RuntimeError, match="without a start"):
            lanes.wait()
        lanes.start()
        with pytest.raises(RuntimeError, match=r"start\(\) before the last round's wait\(\)"):
            lanes.start()
        assert lanes.wait() == [1]
        with pytest.raises(RuntimeError, match="without a start"):
            lanes.wait()
    finally:
        lanes.close()


def test_a_lane_that_slept_past_its_polls_still_takes_the_next_round():
    lanes = Lanes([lambda: "here", lambda: "there"])
    try:
        for _ in range(2):
            time.sleep(0.1)  # longer than the polling: the thread blocks on its event
            lanes.start()
            assert lanes.wait() == ["here", "there"]
    finally:
        lanes.close()


def test_poll_sees_a_counter_another_thread_publishes():
    counters = np.zeros(2, dtype=np.int64)
    assert not handoff.poll(counters, 1, 1, polls=100)

    def later() -> None:
        time.sleep(0.01)
        handoff.publish(counters, 1, 3)

    t = threading.Thread(target=later)
    t.start()
    deadline = time.monotonic() + 5.0
    while not handoff.poll(counters, 1, 3) and time.monotonic() < deadline:
        pass
    t.join()
    assert counters.tolist() == [0, 3]
    assert handoff.poll(counters, 1, 2, polls=0)
