"""Recording a source to JSON lines and replaying it."""

from __future__ import annotations

import numpy as np
import pytest

from offboard.mocap.base import MocapSample, PushSource, make_source
from offboard.mocap.replay import JsonlRecorder, read_jsonl
from typedconfig import ConfigError


def test_recorded_samples_replay_in_order_with_dropouts(tmp_path):
    path = tmp_path / "poses.jsonl"
    rec = JsonlRecorder(path)
    with PushSource() as src:
        src.add_listener(rec)
        for k in range(10):
            pos = np.array([0.01 * k, 0.0, 0.0]) if k != 5 else np.full(3, np.nan)
            src.push(MocapSample("salamander", 0.01 * k, 0.01 * k, pos, np.array([1.0, 0, 0, 0])))
    rec.close()
    assert [s.tracked for s in read_jsonl(path)].count(False) == 1

    seen: list[MocapSample] = []
    replay = make_source("replay", path=str(path), speed=20.0)
    replay.add_listener(seen.append)
    with replay:
        assert replay.finished.wait(10.0)
    assert [s.t_capture for s in seen] == pytest.approx([0.01 * k for k in range(10)])
    assert not seen[5].tracked
    assert seen[9].position[0] == pytest.approx(0.09)


def test_missing_recording_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        make_source("replay", path=str(tmp_path / "nope.jsonl")).start()
