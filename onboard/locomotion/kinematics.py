"""Leg forward kinematics and Jacobians taken from the MJCF (the single source of kinematics).

Everything is expressed in each leg's girdle frame (the parent body of the leg's first joint), so
the leg kinematics do not depend on the spine angles. A private ``MjData`` holds the trunk at the
origin with the spine straight; only the 16 leg joints are set.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hal.robot import RobotDescription

LEG_ORDER = ("LF", "RF", "LH", "RH")


@dataclass(frozen=True)
class LegIndex:
    """Resolved ids of the four legs (arrays ordered as LEG_ORDER)."""

    joint_idx: np.ndarray  # (4, 4) indices into the 19-joint vector
    qpos_adr: np.ndarray  # (4, 4)
    dof_adr: np.ndarray  # (4, 4)
    foot_site: np.ndarray  # (4,)
    girdle_body: np.ndarray  # (4,)


CHAIN_BODY = 0
CHAIN_HINGE = 1


@dataclass(frozen=True)
class LegChain:
    """The four legs as operation lists (girdle frame to foot), arrays for the compiled kernel.

    Operation i of leg k is a body transform (``kind`` CHAIN_BODY: translate by ``vec``, rotate by
    ``mat``) or a hinge (CHAIN_HINGE: leg joint ``joint``, anchor ``vec``, unit ``axis``, all in
    the current body frame); ``site`` is the foot site in the last body's frame.
    """

    kind: np.ndarray  # (4, n) int
    joint: np.ndarray  # (4, n) int, -1 for body transforms
    vec: np.ndarray  # (4, n, 3)
    mat: np.ndarray  # (4, n, 3, 3)
    axis: np.ndarray  # (4, n, 3)
    count: np.ndarray  # (4,) operations used per leg
    qpos0: np.ndarray  # (4, 4) joint reference angles
    site: np.ndarray  # (4, 3)


class LegKinematics:
    """Foot positions and 3x4 Jacobians of the four legs, in girdle frames, from the MJCF."""

    def __init__(self, robot: RobotDescription, model: mujoco.MjModel | None = None) -> None:
        self.robot = robot
        self.model = model if model is not None else robot.load_model(scene=False)
        self.data = mujoco.MjData(self.model)
        m = self.model
        names = robot.joint_names
        jidx, qadr, dadr, sites, girdles, jids = [], [], [], [], [], []
        for leg in LEG_ORDER:
            spec = robot.spec.legs[leg]
            ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in spec.joints]
            jidx.append([names.index(j) for j in spec.joints])
            qadr.append([m.jnt_qposadr[i] for i in ids])
            dadr.append([m.jnt_dofadr[i] for i in ids])
            sites.append(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, spec.foot_site))
            girdles.append(m.body_parentid[m.jnt_bodyid[ids[0]]])
            jids.extend(ids)
        self._jnt_ids = np.array(jids)
        self.index = LegIndex(
            np.array(jidx), np.array(qadr), np.array(dadr), np.array(sites), np.array(girdles)
        )
        self.lower = robot.lower[self.index.joint_idx]
        self.upper = robot.upper[self.index.joint_idx]
        self._qadr = self.index.qpos_adr.ravel()
        self._jnt_lists = self._jnt_ids.reshape(4, 4).tolist()
        # Each leg's 4 joints are consecutive in qpos (one kinematic chain), so slices suffice.
        self._leg_qpos_start = [int(a[0]) for a in self.index.qpos_adr]
        if not all(list(a) == list(range(a[0], a[0] + 4)) for a in self.index.qpos_adr):
            raise ValueError("each leg's joints must form one chain (consecutive qpos entries)")
        self.data.qpos[:] = m.qpos0
        self.data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_kinematics(m, self.data)
        self._girdle_pos = self.data.xpos[self.index.girdle_body].copy()
        self._girdle_list = self._girdle_pos.tolist()
        rot = self.data.xmat[self.index.girdle_body].reshape(4, 3, 3)
        if not np.allclose(rot, np.eye(3), atol=1e-9):
            raise ValueError("girdle frames must be aligned with the trunk at the zero pose")

    def forward(self, q_legs: np.ndarray, jacobian: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Foot positions (4, 3) and Jacobians (4, 3, 4) for leg joint angles ``q_legs`` (4, 4)."""
        feet, cols = self.forward_columns(q_legs, jacobian)
        jac = np.array(cols).transpose(0, 2, 1) if jacobian else np.zeros((4, 3, 4))
        return np.array(feet), jac

    def forward_columns(
        self, q_legs: np.ndarray, jacobian: bool = True
    ) -> tuple[list[list[float]], list[list[tuple[float, float, float]]]]:
        """Foot positions (4 x 3 lists, girdle frames) and, per leg, the 4 Jacobian columns.

        Hinge column = joint axis x (foot - joint anchor), in the world frame (= girdle frames
        here). Plain floats: numpy's per-call overhead dominates on arrays this small.
        """
        m, d = self.model, self.data
        qpos = d.qpos
        for k, start in enumerate(self._leg_qpos_start):
            qpos[start : start + 4] = q_legs[k]
        mujoco.mj_kinematics(m, d)
        foot = d.site_xpos[self.index.foot_site]
        fl = foot.tolist()
        gp = self._girdle_list
        feet = [[f[0] - g[0], f[1] - g[1], f[2] - g[2]] for f, g in zip(fl, gp, strict=True)]
        if not jacobian:
            return feet, []
        axes = d.xaxis.tolist()
        anchors = d.xanchor.tolist()
        cols = []
        for k in range(4):
            fx, fy, fz = fl[k]
            leg = []
            for j in self._jnt_lists[k]:
                ax, ay, az = axes[j]
                px, py, pz = anchors[j]
                rx, ry, rz = fx - px, fy - py, fz - pz
                leg.append((ay * rz - az * ry, az * rx - ax * rz, ax * ry - ay * rx))
            cols.append(leg)
        return feet, cols

    def chain(self) -> LegChain:
        """Each leg's kinematic chain from its girdle frame to the foot site, read from the MJCF.

        The compiled kernel evaluates the same transforms as ``mj_kinematics`` (parent pose, then
        each hinge about its anchor), so it needs no MjData.
        """
        m = self.model
        bodies = [self._bodies_to_foot(k) for k in range(4)]
        n_ops = max(len(b) + int(sum(m.body_jntnum[x] for x in b)) for b in bodies)
        kind = np.zeros((4, n_ops), np.int64)
        joint = np.full((4, n_ops), -1, np.int64)
        vec = np.zeros((4, n_ops, 3))
        mat = np.zeros((4, n_ops, 3, 3))
        axis = np.zeros((4, n_ops, 3))
        count = np.zeros(4, np.int64)
        qpos0 = np.zeros((4, 4))
        site = np.zeros((4, 3))
        for k in range(4):
            i = 0
            for body in bodies[k]:
                kind[k, i] = CHAIN_BODY
                vec[k, i] = m.body_pos[body]
                mujoco.mju_quat2Mat(mat[k, i].reshape(9), m.body_quat[body])
                i += 1
                for jid in range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body]):
                    if m.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE:
                        raise ValueError(
                            f"leg {LEG_ORDER[k]}: joint {m.joint(jid).name!r} is not a hinge; "
                            "the compiled locomotion kernel handles hinge legs only"
                        )
                    j = self._jnt_lists[k].index(jid)
                    kind[k, i], joint[k, i] = CHAIN_HINGE, j
                    vec[k, i], axis[k, i] = m.jnt_pos[jid], m.jnt_axis[jid]
                    qpos0[k, j] = m.qpos0[m.jnt_qposadr[jid]]
                    i += 1
            count[k] = i
            site[k] = m.site_pos[self.index.foot_site[k]]
        return LegChain(kind, joint, vec, mat, axis, count, qpos0, site)

    def _bodies_to_foot(self, k: int) -> list[int]:
        m = self.model
        body = int(m.site_bodyid[self.index.foot_site[k]])
        girdle = int(self.index.girdle_body[k])
        bodies = []
        while body != girdle:
            if body == 0:
                raise ValueError(f"leg {LEG_ORDER[k]}: foot site is not below its girdle body")
            bodies.append(body)
            body = int(m.body_parentid[body])
        return bodies[::-1]

    def home_legs(self) -> np.ndarray:
        """Leg joint angles (4, 4) of the home keyframe."""
        return self.robot.home_qpos(self.model)[self.index.joint_idx]
