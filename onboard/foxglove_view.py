"""The services' telemetry records as Foxglove's well-known messages (what Foxglove draws in 3D).

:class:`FoxgloveView` turns a record (channel, time, JSON-ready dict, as the services hand them
to :class:`wire.telemetry.Recorder`) into zero or more ``(topic, message)`` pairs:

============================  ===================  ============================================
record                        topic                Foxglove schema
============================  ===================  ============================================
``/pose`` (onboard mocap),    ``/tf``              ``foxglove.FrameTransforms``: world -> trunk
``/mocap`` (offboard)         ``/mocap_pose``      ``foxglove.PoseInFrame`` (frame ``world``)
                              ``/scene/trajectory`` ``foxglove.SceneUpdate``: the trunk's path
``/state``                    ``/tf``              ``foxglove.FrameTransforms``: every body of the
                                                   model relative to its parent (forward
                                                   kinematics of the measured joints)
                              ``/joints/measured``  ``foxglove.JointStates`` (rad)
                              ``/joints/target``    ``foxglove.JointStates`` (rad, after the clamp)
``/path``                     ``/scene/path``      ``foxglove.SceneUpdate``: the target path
``/mode``, ``/supervisor``,   ``/log``             ``foxglove.Log``: mode changes, stop causes,
``/estop``, ``/fault``                             e-stops and faults
============================  ===================  ============================================

The ``foxglove-sdk`` package (extra ``foxglove``) is imported here only, and only when a view is
made: :func:`make_view` returns None without it, so a service records its JSON channels alone.
Runs on the recorder's thread, never on the control loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

WORLD = "world"
TRAJECTORY_EVERY_NS = 500_000_000  # a scene update of the trajectory at most twice a second
TRAJECTORY_MIN_STEP_M = 0.005
TRAJECTORY_MAX_POINTS = 20000
PATH_EVERY_NS = 5_000_000_000  # the path again now and then, for live clients that join late

INSTALL_HINT = "pip install 'salamander-stack[foxglove]' (the foxglove-sdk package)"


class FoxgloveMissingError(ImportError):
    """The foxglove-sdk package is not installed (says how to install it)."""


def foxglove_messages() -> Any:
    """The SDK's message module; FoxgloveMissingError naming the extra when it is missing."""
    try:
        import foxglove.messages as messages
    except ImportError:
        raise FoxgloveMissingError(
            f"Foxglove support needs the foxglove-sdk package: {INSTALL_HINT}"
        ) from None
    return messages


class BodyTree:
    """Forward kinematics of the robot model: each body's pose relative to its parent for a
    joint vector (names and order of robot.yaml), with the trunk's free joint at the origin."""

    def __init__(self, model: Any, joint_names: Sequence[str]) -> None:
        import mujoco

        self._mj = mujoco
        self.model = model
        self.data = mujoco.MjData(model)
        self.data.qpos[:] = model.qpos0
        self._qadr = [
            int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)])
            for n in joint_names
        ]
        self.names = [
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
            for b in range(model.nbody)
        ]
        free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        self.root = int(model.jnt_bodyid[free[0]]) if free else 1
        if free:
            adr = int(model.jnt_qposadr[free[0]])
            self.data.qpos[adr : adr + 7] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)

    @property
    def root_name(self) -> str:
        """The trunk's frame name (the body of the free joint)."""
        return self.names[self.root]

    def relative(self, q: Sequence[float]) -> list[tuple[str, str, list[float], list[float]]]:
        """(parent, child, position, quaternion w-x-y-z) for every body below the trunk."""
        mj, m, d = self._mj, self.model, self.data
        for adr, v in zip(self._qadr, q, strict=False):
            d.qpos[adr] = v
        mj.mj_kinematics(m, d)
        out = []
        for b in range(m.nbody):
            p = int(m.body_parentid[b])
            if b == self.root or b == 0 or p == 0:
                continue
            inv = np.empty(4)
            mj.mju_negQuat(inv, d.xquat[p])
            rel_q = np.empty(4)
            mj.mju_mulQuat(rel_q, inv, d.xquat[b])
            rel_p = np.empty(3)
            mj.mju_rotVecQuat(rel_p, d.xpos[b] - d.xpos[p], inv)
            out.append((self.names[p], self.names[b], rel_p.tolist(), rel_q.tolist()))
        return out


class FoxgloveView:
    """Converts records to Foxglove messages (stateful: it accumulates the trajectory)."""

    def __init__(
        self, joint_names: Sequence[str], body_tree: BodyTree | None = None, trunk: str = "trunk"
    ) -> None:
        self.m = foxglove_messages()
        self.joint_names = list(joint_names)
        self.tree = body_tree
        self.trunk = body_tree.root_name if body_tree is not None else trunk
        self._trajectory: list[tuple[float, float, float]] = []
        self._trajectory_sent_ns: int | None = None
        self._path: list[Sequence[float]] | None = None
        self._path_sent_ns: int | None = None

    # helpers --------------------------------------------------------------------------------
    def _stamp(self, t_ns: int) -> Any:
        return self.m.Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)

    def _transform(
        self, t_ns: int, parent: str, child: str, p: Sequence[float], q: Sequence[float]
    ) -> Any:
        m = self.m
        return m.FrameTransform(
            timestamp=self._stamp(t_ns),
            parent_frame_id=parent,
            child_frame_id=child,
            translation=m.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            rotation=m.Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0])),
        )

    def _line(
        self,
        t_ns: int,
        entity: str,
        points: Sequence[Sequence[float]],
        rgba: tuple[float, ...],
        width: float,
    ) -> Any:
        m = self.m
        line = m.LinePrimitive(
            type=m.LinePrimitiveLineType.LineStrip,
            thickness=width,
            scale_invariant=False,
            points=[
                m.Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]) if len(p) > 2 else 0.0)
                for p in points
            ],
            color=m.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
        )
        entity_msg = m.SceneEntity(
            timestamp=self._stamp(t_ns), frame_id=WORLD, id=entity, lines=[line]
        )
        return m.SceneUpdate(entities=[entity_msg])

    def _log(self, t_ns: int, level: str, name: str, text: str) -> Any:
        return self.m.Log(
            timestamp=self._stamp(t_ns),
            level=getattr(self.m.LogLevel, level),
            message=text,
            name=name,
        )

    def _joints(self, t_ns: int, values: Sequence[float]) -> Any:
        m = self.m
        joints = [
            m.JointState(name=n, position=float(v))
            for n, v in zip(self.joint_names, values, strict=False)
            if v is not None and math.isfinite(v)
        ]
        return m.JointStates(timestamp=self._stamp(t_ns), joints=joints)

    # the conversion -------------------------------------------------------------------------
    def convert(self, channel: str, t_ns: int, rec: dict[str, Any]) -> list[tuple[str, Any]]:
        """The Foxglove messages for one record (empty for channels with no Foxglove meaning)."""
        handler = getattr(self, "_on_" + channel.strip("/").replace("/", "_"), None)
        return [] if handler is None else handler(t_ns, rec)

    def _trunk_pose(
        self, t_ns: int, p: Sequence[float], q: Sequence[float]
    ) -> list[tuple[str, Any]]:
        m = self.m
        out: list[tuple[str, Any]] = [
            ("/tf", m.FrameTransforms(transforms=[self._transform(t_ns, WORLD, self.trunk, p, q)])),
            (
                "/mocap_pose",
                m.PoseInFrame(
                    timestamp=self._stamp(t_ns),
                    frame_id=WORLD,
                    pose=m.Pose(
                        position=m.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                        orientation=m.Quaternion(
                            x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0])
                        ),
                    ),
                ),
            ),
        ]
        last = self._trajectory[-1] if self._trajectory else None
        if last is None or math.hypot(p[0] - last[0], p[1] - last[1]) >= TRAJECTORY_MIN_STEP_M:
            self._trajectory.append((float(p[0]), float(p[1]), 0.0))
            del self._trajectory[:-TRAJECTORY_MAX_POINTS]
        if len(self._trajectory) >= 2 and (
            self._trajectory_sent_ns is None
            or t_ns - self._trajectory_sent_ns >= TRAJECTORY_EVERY_NS
        ):
            self._trajectory_sent_ns = t_ns
            out.append(
                (
                    "/scene/trajectory",
                    self._line(t_ns, "trajectory", self._trajectory, (0.9, 0.3, 0.1, 1.0), 0.01),
                )
            )
        if self._path is not None and t_ns - (self._path_sent_ns or 0) >= PATH_EVERY_NS:
            out += self._path_update(t_ns)
        return out

    def _path_update(self, t_ns: int) -> list[tuple[str, Any]]:
        self._path_sent_ns = t_ns
        return [
            ("/scene/path", self._line(t_ns, "path", self._path or [], (0.1, 0.5, 0.9, 1.0), 0.01))
        ]

    def _on_pose(self, t_ns: int, rec: dict[str, Any]) -> list[tuple[str, Any]]:
        if not rec.get("tracked", True) or rec.get("position") is None:
            return []
        return self._trunk_pose(t_ns, rec["position"], rec["quaternion"])

    def _on_mocap(self, t_ns: int, rec: dict[str, Any]) -> list[tuple[str, Any]]:
        return self._trunk_pose(t_ns, (rec["x"], rec["y"], rec["z"]), rec["quaternion"])

    def _on_state(self, t_ns: int, rec: dict[str, Any]) -> list[tuple[str, Any]]:
        measured, applied = rec.get("measured") or [], rec.get("applied") or []
        out: list[tuple[str, Any]] = [
            ("/joints/measured", self._joints(t_ns, measured)),
            ("/joints/target", self._joints(t_ns, applied)),
        ]
        if self.tree is not None and len(measured) == len(self.joint_names):
            tfs = [self._transform(t_ns, *r) for r in self.tree.relative(measured)]
            out.append(("/tf", self.m.FrameTransforms(transforms=tfs)))
        return out

    def _on_path(self, t_ns: int, rec: dict[str, Any]) -> list[tuple[str, Any]]:
        self._path = [tuple(map(float, p)) for p in rec["points"]]
        return self._path_update(t_ns)

    def _on_mode(self, t_ns: int, rec: dict[str, Any]) -> list[tuple[str, Any]]:
        mode = rec.get("mode")
        level = (
            "Warning" if mode in ("SAFE_STOP", "ESTOP") else "Error" if mode == "FAULT" else "Info"
        )
        text = f"mode {rec.get('previous')} -> {mode}: {rec.get('reason')}"
        return [("/log", self._log(t_ns, level, "mode", text))]

    def _on_supervisor(self, t_ns: int, rec: dict[str, Any]) -> list[tuple[str, Any]]:
        level = "Info" if rec.get("ok") else "Warning"
        text = "ok" if rec.get("ok") else f"stop ({rec.get('cause')}): {rec.get('reason')}"
        return [("/log", self._log(t_ns, level, "supervisor", text))]

    def _on_estop(self, t_ns: int, rec: dict[str, Any]) -> list[tuple[str, Any]]:
        text = " ".join(f"{k}={v}" for k, v in rec.items())
        return [("/log", self._log(t_ns, "Warning", "estop", text))]

    def _on_fault(self, t_ns: int, rec: dict[str, Any]) -> list[tuple[str, Any]]:
        return [("/log", self._log(t_ns, "Error", "fault", str(rec.get("fault"))))]


def make_view(robot: Any | None, required: bool = False) -> FoxgloveView | None:
    """A view for ``robot`` (a RobotDescription; None: no body frames); None when the SDK is
    missing, unless ``required`` (then FoxgloveMissingError)."""
    try:
        foxglove_messages()
    except FoxgloveMissingError:
        if required:
            raise
        return None
    if robot is None:
        return FoxgloveView(())
    return FoxgloveView(
        robot.joint_names, BodyTree(robot.load_model(scene=False), robot.joint_names)
    )
