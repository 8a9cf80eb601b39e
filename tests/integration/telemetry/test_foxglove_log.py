"""The MCAP logs of `salamander demo --log` carry Foxglove's well-known schemas beside the JSON
channels: frames, the path and the trajectory as scene entities, the mocap pose, joint states,
and a log of modes and stops; read with the `mcap` reader and decoded from the file's schemas."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import pytest
from mcap.reader import make_reader

from hal.robot import load_robot
from tests.integration.telemetry.foxglove_decode import decoder

pytestmark = [pytest.mark.hil, pytest.mark.slow]

pytest.importorskip("foxglove", reason="the foxglove extra is part of .[all]")


def _messages(path: Path) -> tuple[dict[str, str], dict[str, list]]:
    """Schema name per topic, and the decoded messages per topic (JSON or protobuf)."""
    schemas: dict[str, str] = {}
    out: dict[str, list] = defaultdict(list)
    decoders: dict[int, object] = {}
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            schemas[channel.topic] = schema.name
            if channel.message_encoding == "json":
                out[channel.topic].append(json.loads(message.data))
            else:
                assert channel.message_encoding == "protobuf"
                assert schema.encoding == "protobuf"
                if schema.id not in decoders:
                    decoders[schema.id] = decoder(schema.name, schema.data)
                out[channel.topic].append(decoders[schema.id](message.data))  # type: ignore[operator]
    return schemas, out


@pytest.fixture(scope="module")
def logs(demo_logs: dict[str, Path]) -> dict[str, tuple[dict, dict]]:
    return {name: _messages(p) for name, p in demo_logs.items()}


def test_both_logs_register_the_foxglove_schemas_of_their_views(logs) -> None:
    offboard, _ = logs["offboard"]
    onboard, _ = logs["onboard"]
    expected = {
        "/tf": "foxglove.FrameTransforms",
        "/mocap_pose": "foxglove.PoseInFrame",
        "/scene/trajectory": "foxglove.SceneUpdate",
        "/log": "foxglove.Log",
    }
    for schemas in (offboard, onboard):
        assert {t: schemas.get(t) for t in expected} == expected
    assert offboard["/scene/path"] == "foxglove.SceneUpdate"
    assert offboard["/joints/measured"] == "foxglove.JointStates"
    assert offboard["/joints/target"] == "foxglove.JointStates"
    assert onboard["/state"] == "json"  # the JSON channels stay for scripts


def test_frames_link_the_world_to_the_trunk_and_the_trunk_to_every_leg(logs) -> None:
    _, msgs = logs["offboard"]
    edges = {(t.parent_frame_id, t.child_frame_id) for m in msgs["/tf"] for t in m.transforms}
    assert ("world", "trunk") in edges
    children = {c for _, c in edges}
    for leg in ("LF", "RF", "LH", "RH"):
        assert {f"{leg}_upper", f"{leg}_lower"} <= children
    q = msgs["/tf"][0].transforms[0].rotation
    assert abs(q.x**2 + q.y**2 + q.z**2 + q.w**2 - 1.0) < 1e-6


def test_the_path_and_the_trajectory_are_lines_in_the_world_frame(logs) -> None:
    _, msgs = logs["offboard"]
    path = msgs["/scene/path"][0].entities[0]
    assert path.frame_id == "world" and path.id == "path"
    xs = [p.x for p in path.lines[0].points]
    assert xs[0] == pytest.approx(0.0, abs=1e-9) and xs[-1] == pytest.approx(0.3, abs=1e-9)
    trajectory = msgs["/scene/trajectory"][-1].entities[0]
    pts = trajectory.lines[0].points
    assert len(pts) >= 10
    assert pts[-1].x - pts[0].x > 0.2  # the trunk walked the 0.3 m path
    samples = {(round(m["x"], 9), round(m["y"], 9)) for m in msgs["/mocap"]}
    assert all((round(p.x, 9), round(p.y, 9)) in samples for p in pts)  # the mocap trunk path


def test_joint_states_carry_the_robot_yaml_names_in_radians(logs) -> None:
    _, msgs = logs["offboard"]
    js = msgs["/joints/measured"][-1]
    assert [j.name for j in js.joints] == list(load_robot("salamander").joint_names)
    state = msgs["/state"][-1]
    assert [j.position for j in js.joints] == pytest.approx(state["measured"])


def test_mode_changes_and_stop_causes_are_log_messages(logs) -> None:
    _, msgs = logs["offboard"]
    texts = [m.message for m in msgs["/log"]]
    assert any("-> WALK" in t for t in texts)
    assert any(t.startswith("stop (complete)") for t in texts)


def test_the_shipped_layout_shows_channels_and_fields_the_offboard_log_holds(logs) -> None:
    layout = json.loads(
        (Path(__file__).resolve().parents[3] / "docs/foxglove/salamander.json").read_text()
    )
    panels: list[dict] = []

    def walk(node: dict) -> None:
        if node.get("type") == "panel":
            panels.append(node)
        for item in node.get("items", []):
            walk(item["content"])

    walk(layout["content"])
    schemas, msgs = logs["offboard"]
    kinds = {p["panelType"] for p in panels}
    assert {"ThreeDee", "Plot", "StateTransitions", "Log"} <= kinds
    for p in panels:
        for series in p["config"].get("paths", []):
            topic, _, fld = series["value"].partition(".")
            assert topic in schemas, series["value"]
            assert any(m.get(fld) is not None for m in msgs[topic]), series["value"]
        if p["panelType"] == "Log":
            assert schemas[p["config"]["topicToRender"]] == "foxglove.Log"
    three_d = next(p for p in panels if p["panelType"] == "ThreeDee")["config"]
    edges = {(t.child_frame_id) for m in msgs["/tf"] for t in m.transforms}
    assert three_d["followTf"] in edges and three_d["fixedFrame"] == "world"
