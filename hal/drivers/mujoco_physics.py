"""The simulation core of the ``mujoco`` driver: model, servo loop, command delay line, randomization.

No threads and no wall clock here: time is the simulation's own (``data.time``), advanced in whole
physics steps by the caller. The driver adds the lifecycle, pacing, locking and calibration errors.
All model arrays are addressed through index arrays resolved once by name (dm_control pattern).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from hal.drivers import mujoco_kernel
from hal.errors import DriverIOError
from hal.robot import RobotDescription
from hal.types import Pose
from typedconfig import ConfigError

#: A scale factor given as a fixed value or as a (low, high) range sampled uniformly on each reset.
Scale = float | tuple[float, float]

_QPOS = int(mujoco.mjtWarning.mjWARN_BADQPOS)
_QVEL = int(mujoco.mjtWarning.mjWARN_BADQVEL)
_QACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
_DIVERGENCE = np.array((_QPOS, _QVEL, _QACC), dtype=np.int64)
_BAD_STATE = (
    (_QPOS, "mjWARN_BADQPOS (NaN, Inf or huge joint position)"),
    (_QVEL, "mjWARN_BADQVEL (NaN, Inf or huge joint velocity)"),
    (_QACC, "mjWARN_BADQACC (NaN, Inf or huge acceleration)"),
)


@dataclass(frozen=True)
class Randomization:
    """Domain-randomization settings applied on every reset; each scale multiplies a nominal value."""

    friction_scale: Scale = 1.0
    mass_scale: Scale = 1.0
    kp_scale: Scale = 1.0
    latency: Scale | None = None  # None keeps the configured command latency


def _sample(value: Scale, rng: np.random.Generator, name: str, lo_ok: float) -> float:
    if isinstance(value, tuple | list):
        if len(value) != 2:
            raise ValueError(f"{name}: give a number or a (low, high) range, got {value!r}")
        lo, hi = (float(v) for v in value)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo_ok <= lo <= hi):
            raise ValueError(f"{name}: range {value!r} must be finite with {lo_ok} <= low <= high")
        return float(rng.uniform(lo, hi))
    v = float(value)
    if not (math.isfinite(v) and v >= lo_ok):
        raise ValueError(f"{name}: {value!r} must be a finite number >= {lo_ok}")
    return v


class StateRecord:
    """A lockstep run's state after each tick, in preallocated arrays (:meth:`Simulation.record`).

    Rows are ticks: :attr:`t` the time the state belongs to, :attr:`sites` the world positions
    of all the model's sites, :attr:`xmat` the trunk site's rotation matrix and :attr:`quat` its
    quaternion (w first, ``mju_mat2Quat``), :attr:`com` the
    robot's centre of mass; :attr:`contacts` per leg whether its foot touches the floor, every
    ``contact_every``-th tick (rows 0, k, 2k, ...), as reading contacts costs more. :attr:`n`
    counts the rows filled.
    """

    def __init__(self, ticks: int, nsite: int, legs: int, contact_every: int) -> None:
        if ticks < 1 or contact_every < 1:
            raise ValueError(f"ticks ({ticks}) and contact_every ({contact_every}) must be >= 1")
        self.t = np.empty(ticks)
        self.sites = np.empty((ticks, nsite, 3))
        self.xmat = np.empty((ticks, 9))
        self.quat = np.empty((ticks, 4))
        self.com = np.empty((ticks, 3))
        self.contacts = np.zeros(((ticks + contact_every - 1) // contact_every, legs), bool)
        self.contact_every = contact_every
        self.n = 0


class Simulation:
    """MuJoCo model of one robot with servo-like position actuators and a command delay line."""

    def __init__(
        self,
        robot: RobotDescription,
        latency: float = 0.0,
        scene_overrides: Mapping[str, Any] | None = None,
        seed: int = 0,
    ) -> None:
        self.robot = robot
        self.model = robot.load_model(scene=True)
        _apply_overrides(self.model, scene_overrides or {})
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.timestep = float(m.opt.timestep)
        self.joint_names = robot.joint_names

        def ident(kind: Any, name: str) -> int:
            i = mujoco.mj_name2id(m, kind, name)
            if i < 0:
                raise ConfigError(
                    robot.source, name, f"{kind.name} {name!r} not in {robot.scene_path}"
                )
            return i

        J = mujoco.mjtObj.mjOBJ_JOINT
        jids = np.array([ident(J, n) for n in self.joint_names])
        self.qpos_adr = m.jnt_qposadr[jids].copy()
        self.dof_adr = m.jnt_dofadr[jids].copy()
        self.actuator_ids = np.array(
            [ident(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in self.joint_names]
        )
        self.trunk_body = ident(mujoco.mjtObj.mjOBJ_BODY, robot.spec.trunk_body)
        self.trunk_site = ident(mujoco.mjtObj.mjOBJ_SITE, robot.spec.trunk_site)
        self.legs = tuple(robot.spec.legs)
        self.foot_sites = np.array(
            [ident(mujoco.mjtObj.mjOBJ_SITE, robot.spec.legs[leg].foot_site) for leg in self.legs]
        )
        # Each foot is the geom of the foot site's body closest to the site; floor = world geoms.
        self._geom_leg = np.full(m.ngeom, -1)
        for k, sid in enumerate(self.foot_sites):
            body = m.site_bodyid[sid]
            geoms = np.flatnonzero(m.geom_bodyid == body)
            if geoms.size == 0:
                raise ConfigError(
                    robot.source, f"legs.{self.legs[k]}", "foot site body has no geom"
                )
            dist = np.linalg.norm(m.geom_pos[geoms] - m.site_pos[sid], axis=1)
            self._geom_leg[geoms[np.argmin(dist)]] = k
        # Leg of a contact's geom pair (either order) when it is a foot on a world geom, else -1:
        # one lookup per contact instead of per-side tests.
        world = np.flatnonzero(m.geom_bodyid == 0)
        self._pair_leg = np.full((m.ngeom, m.ngeom), -1)
        for g in np.flatnonzero(self._geom_leg >= 0):
            self._pair_leg[g, world] = self._pair_leg[world, g] = self._geom_leg[g]
        self._pair_leg_flat = self._pair_leg.reshape(-1)
        self._pair_stride = np.array((m.ngeom, 1))
        self._bins = len(self.legs) + 1

        # Nominal values that randomization scales and torque-off zeroes.
        self._gain0 = m.actuator_gainprm.copy()
        self._bias0 = m.actuator_biasprm.copy()
        self._friction0 = m.geom_friction.copy()
        self._mass0 = m.body_mass.copy()
        self._inertia0 = m.body_inertia.copy()
        self._kp_scale = 1.0
        self._torque = False

        self._rng = np.random.default_rng(seed)
        self.randomization = Randomization()
        self.nominal_latency = self._check_latency(latency)
        self.latency = self.nominal_latency
        self._latency_steps = self._steps_for(self.latency)
        # The delay line: a ring of (physics step it acts at, targets), oldest at _head; it grows
        # (rarely: only when more commands are in flight than ever before) instead of allocating
        # per command.
        self._due = np.zeros(8, dtype=np.int64)
        self._queued = np.zeros((8, len(self.joint_names)))
        self._head = 0
        self._count = 0
        self._flags = np.zeros((2, len(self.joint_names)), dtype=bool)
        self._step = 0
        self._kin_stale = True
        # Live views into MjData (its buffers never move), to save attribute look-ups per tick.
        self._warn = self.data.warning.number
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        d = self.data
        self._site_xpos = d.site_xpos
        self._trunk_xmat = d.site_xmat[self.trunk_site]
        self._trunk_com = d.subtree_com[self.trunk_body]
        self.reset()
        # What the compiled periods record from (the home keyframe has contacts to check the
        # views against); placeholders of the same array types when the views are not found.
        views = mujoco_kernel.state_views(d)
        self._contacts_at = mujoco_kernel.contacts_address(d) if views else None
        ncon, time, geoms = views or (
            np.zeros(1, np.int32),
            np.zeros(1),
            np.zeros((1, 2), np.int32)[:, :2],
        )
        self._source = (
            self._site_xpos,
            self._trunk_xmat,
            self._trunk_com,
            time,
            ncon,
            geoms,
            self._pair_leg_flat,
            m.ngeom,
            self.timestep,
        )
        self._no_record = (
            0,
            np.empty(0),
            np.empty((0, m.nsite, 3)),
            np.empty((0, 9)),
            np.empty((0, 4)),
            np.empty((0, 3)),
            np.zeros((0, len(self.legs)), bool),
            1,
        )

    # --- configuration ---------------------------------------------------------------------
    def substeps(self, period: float) -> int:
        """Physics steps per control period; refuses a period that is not a whole multiple."""
        n = round(period / self.timestep)
        if n < 1 or abs(n * self.timestep - period) > 1e-9 * max(period, 1.0):
            raise ConfigError(
                str(self.robot.scene_path),
                "period",
                f"control period {period} s is not an integer multiple of the MuJoCo timestep "
                f"{self.timestep} s; use k * {self.timestep} s",
            )
        return n

    def _check_latency(self, latency: float) -> float:
        lat = float(latency)
        if not (math.isfinite(lat) and lat >= 0.0):
            raise ValueError(f"command latency must be a finite number >= 0 s, got {latency!r}")
        return lat

    def _steps_for(self, latency: float) -> int:
        # A command can only act from a physics step boundary: round up, forgiving float noise.
        return math.ceil(latency / self.timestep - 1e-9)

    def randomize(
        self,
        friction_scale: Scale = 1.0,
        mass_scale: Scale = 1.0,
        kp_scale: Scale = 1.0,
        latency: Scale | None = None,
    ) -> None:
        """Set domain randomization for the next resets (values, or (low, high) ranges)."""
        settings = Randomization(friction_scale, mass_scale, kp_scale, latency)
        probe = np.random.default_rng(0)  # validate now, so a bad value fails here, not at reset
        _sample(settings.friction_scale, probe, "friction_scale", 0.0)
        _sample(settings.mass_scale, probe, "mass_scale", 1e-6)
        _sample(settings.kp_scale, probe, "kp_scale", 0.0)
        if settings.latency is not None:
            _sample(settings.latency, probe, "latency", 0.0)
        self.randomization = settings

    def _apply_randomization(self) -> None:
        r, m = self.randomization, self.model
        m.geom_friction[:] = self._friction0 * _sample(r.friction_scale, self._rng, "friction", 0.0)
        mass = _sample(r.mass_scale, self._rng, "mass_scale", 1e-6)
        m.body_mass[:] = self._mass0 * mass
        m.body_inertia[:] = self._inertia0 * mass
        self._kp_scale = _sample(r.kp_scale, self._rng, "kp_scale", 0.0)
        self.latency = (
            self.nominal_latency
            if r.latency is None
            else _sample(r.latency, self._rng, "latency", 0.0)
        )
        self._latency_steps = self._steps_for(self.latency)
        mujoco.mj_setConst(m, self.data)

    # --- state -----------------------------------------------------------------------------
    def reset(
        self, keyframe: str | None = None, pose: tuple[float, float, float] | None = None
    ) -> None:
        """Reset to a keyframe (default: the robot's), re-drawing any randomization.

        ``pose`` (x m, y m, yaw rad) places the trunk on the floor plane; the keyframe gives the rest.
        """
        name = keyframe or self.robot.spec.keyframe
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, name)
        if key < 0:
            raise ConfigError(str(self.robot.scene_path), "keyframe", f"no keyframe named {name!r}")
        self._apply_randomization()
        mujoco.mj_resetDataKeyframe(self.model, self.data, key)
        if pose is not None:
            x, y, yaw = (float(v) for v in pose)
            if not all(math.isfinite(v) for v in (x, y, yaw)):
                raise ValueError(f"start pose must be finite, got {pose!r}")
            body = mujoco.mj_name2id(
                self.model, mujoco.mjtObj.mjOBJ_BODY, self.robot.spec.trunk_body
            )
            adr = self.model.jnt_qposadr[self.model.body_jntadr[body]]
            self.data.qpos[adr : adr + 2] = (x, y)
            self.data.qpos[adr + 3 : adr + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self._apply_gains()
        self._count = 0
        self._step = 0
        mujoco.mj_forward(self.model, self.data)
        self._kin_stale = False

    def set_torque(self, on: bool) -> None:
        """Servo torque on (position loop active) or off (zero actuator force; joints limp)."""
        self._torque = bool(on)
        self._apply_gains()

    @property
    def torque(self) -> bool:
        """Whether the servo position loops are active."""
        return self._torque

    def _apply_gains(self) -> None:
        m, ids = self.model, self.actuator_ids
        if self._torque:
            gain, bias = self._gain0[ids].copy(), self._bias0[ids].copy()
            gain[:, 0] *= self._kp_scale
            bias[:, 1] *= self._kp_scale
        else:
            # Position actuator force = gain*ctrl + bias1*q + bias2*qdot: zero them all.
            gain, bias = np.zeros_like(self._gain0[ids]), np.zeros_like(self._bias0[ids])
        m.actuator_gainprm[ids] = gain
        m.actuator_biasprm[ids] = bias

    def hold(self) -> None:
        """Make the servos hold where the joints are now, dropping queued commands."""
        self._count = 0
        self._ctrl[self.actuator_ids] = self._qpos[self.qpos_adr]

    def command(self, targets: np.ndarray) -> None:
        """Queue joint targets (true joint angles, joint order) to act after the latency."""
        if self._latency_steps == 0:
            self._ctrl[self.actuator_ids] = targets
            return
        cap = self._due.shape[0]
        if self._count == cap:
            self._grow()
            cap = self._due.shape[0]
        k = (self._head + self._count) % cap
        self._due[k] = self._step + self._latency_steps
        self._queued[k] = targets
        self._count += 1

    def _grow(self) -> None:
        """Double the delay line's ring, the queued commands first."""
        order = (self._head + np.arange(self._count)) % self._due.shape[0]
        extra = 2 * self._due.shape[0] - self._count
        self._due = np.concatenate((self._due[order], np.zeros(extra, dtype=np.int64)))
        self._queued = np.concatenate(
            (self._queued[order], np.zeros((extra, self._queued.shape[1])))
        )
        self._head = 0

    @property
    def steps(self) -> int:
        """Physics steps taken since the last reset."""
        return self._step

    @property
    def pending(self) -> int:
        """Commands queued in the delay line, not acting yet."""
        return self._count

    def advance(self, nsteps: int) -> None:
        """Step the physics ``nsteps`` times, applying queued commands when they fall due."""
        m, d = self.model, self.data
        if not self._count:  # no delayed command pending (always so without latency): one call
            mujoco.mj_step(m, d, nsteps)
            self._step += nsteps
        else:
            due, queued, cap = self._due, self._queued, self._due.shape[0]
            step, remaining = self._step, nsteps
            while remaining > 0:
                head, count = self._head, self._count
                while count and due[head] <= step:
                    self._ctrl[self.actuator_ids] = queued[head]
                    head = (head + 1) % cap
                    count -= 1
                self._head, self._count = head, count
                chunk = min(remaining, int(due[head]) - step) if count else remaining
                mujoco.mj_step(m, d, chunk)
                step += chunk
                remaining -= chunk
            self._step = step
        self._kin_stale = True
        w = self._warn  # mj_step resets a diverged state, so its warning counters are the evidence
        if w[_QPOS] or w[_QVEL] or w[_QACC]:
            self._diverged()

    def run_clamped(
        self,
        targets: np.ndarray,
        nsteps: int,
        previous: np.ndarray,
        clamp: np.ndarray,
        dt: float,
        max_abs: float,
        sent: np.ndarray,
        counts: np.ndarray,
        mapping: tuple[bool, np.ndarray, np.ndarray],
        read: np.ndarray,
        trunk_xpos: np.ndarray,
        trunk_xmat: np.ndarray,
        record: StateRecord | None = None,
    ) -> tuple[int, int]:
        """The compiled lockstep periods (:func:`hal.drivers.mujoco_kernel.run`): each row of
        ``targets`` clamped into ``sent`` (from ``previous``; ``clamp`` the lower, upper and max
        speed rows, ``counts`` the per-joint clamp counts it adds to), mapped to true angles by
        ``mapping`` (identity, direction, offset), commanded and stepped one period, the trunk
        pose read after the rows ``read`` flags. Returns ``(status, rows done)``, the status one
        of ``mujoco_kernel``'s OK, REFUSED (row ``rows done`` was not finite), DIVERGED; each
        row steps ``nsteps`` physics steps. The state after each row goes into ``record`` if
        given, as :meth:`record` takes it (needs :attr:`records_compiled`)."""
        kern = mujoco_kernel
        kern.load()
        identity, direction, offset = mapping
        if record is None:
            rec = self._no_record
        elif not self.records_compiled:
            raise RuntimeError(
                "this MuJoCo build's contact and time fields were not found for the compiled "
                "recording; record tick by tick (Simulation.record) instead"
            )
        else:
            r = record
            rec = (r.n, r.t, r.sites, r.xmat, r.quat, r.com, r.contacts, r.contact_every)
        ring = np.array((self._head, self._count, self._step, 0), dtype=np.int64)
        site = self.trunk_site
        while True:
            status, rows = kern.run(
                self.model._address,
                self.data._address,
                targets,
                previous,
                clamp,
                dt,
                max_abs,
                sent,
                self._flags,
                counts,
                identity,
                direction,
                offset,
                self._ctrl,
                self.actuator_ids,
                self._due,
                self._queued,
                ring,
                self._latency_steps,
                nsteps,
                self._warn,
                _DIVERGENCE,
                read,
                self._site_xpos[site],
                self.data.site_xmat[site],
                trunk_xpos,
                trunk_xmat,
                rec,
                self._source,
            )
            self._head, self._count, self._step = int(ring[0]), int(ring[1]), int(ring[2])
            if status != kern.RING_FULL:
                break
            self._grow()
            ring[0] = 0
        self._kin_stale = True
        if record is not None:
            # A diverged row is counted as done but not recorded (as a write that raises).
            record.n += rows - (status == kern.DIVERGED)
            now = kern.contacts_address(self.data)
            if now is not None and now != self._contacts_at:
                raise RuntimeError(
                    "MuJoCo moved its contact array during a compiled run, so the recorded foot "
                    "contacts are not valid; record tick by tick (Simulation.record) with this "
                    "MuJoCo build"
                )
        return status, rows

    @property
    def records_compiled(self) -> bool:
        """Whether :meth:`run_clamped` can record states (its views of mjData were found)."""
        return self._contacts_at is not None

    def record(self, record: StateRecord) -> None:
        """Store the state after the tick just run into the next row of ``record``: positions
        as ``mj_step`` left them (see :meth:`snapshot` with ``fresh=False``) and, on every
        ``contact_every``-th row, the foot contacts."""
        k = record.n
        record.t[k] = self.snapshot(record.sites[k], record.xmat[k], record.com[k], fresh=False)
        mujoco.mju_mat2Quat(record.quat[k], record.xmat[k])
        if k % record.contact_every == 0:
            self.contacts_into(record.contacts[k // record.contact_every])
        record.n = k + 1

    def run(
        self,
        targets: np.ndarray,
        nsteps: int,
        read: np.ndarray,
        trunk_xpos: np.ndarray,
        trunk_xmat: np.ndarray,
        record: StateRecord | None = None,
    ) -> None:
        """For each row of ``targets`` (true joint angles): :meth:`command` it, then
        :meth:`advance` ``nsteps``; after each row whose ``read`` flag is set, the trunk site's
        world position and rotation matrix (of the state reached, as :meth:`trunk_pose` gives
        them) go into that row of ``trunk_xpos`` (n, 3) and ``trunk_xmat`` (n, 9), and the
        state into ``record`` if given (:meth:`record`).

        The lockstep driver's period in one call: the same physics as row-by-row calls, without
        their per-call overhead.
        """
        m, d = self.model, self.data
        site = self.trunk_site
        xpos, xmat = d.site_xpos[site], d.site_xmat[site]
        kinematics = mujoco.mj_kinematics
        for i in range(targets.shape[0]):
            self.command(targets[i])
            self.advance(nsteps)
            if record is not None:
                self.record(record)
            if read[i]:
                # Only the site pose is read: mj_comPos (which _kinematics adds) is not needed.
                kinematics(m, d)
                trunk_xpos[i] = xpos
                trunk_xmat[i] = xmat

    def check(self) -> None:
        """Raise DriverIOError if the physics state is not finite (MuJoCo warnings or NaN)."""
        w, q = self._warn, self._qpos
        # q.dot(q) is finite exactly when every entry is finite and not huge (one fast call)
        if w[_QPOS] or w[_QVEL] or w[_QACC] or not math.isfinite(q.dot(q)):
            self._diverged()

    def _diverged(self) -> None:
        for idx, what in _BAD_STATE:
            if self._warn[idx]:
                raise DriverIOError(
                    f"mujoco simulation diverged: {what} near sim time {self.data.time:.4f} s; "
                    "close() and open() the driver (that resets it) and check gains, timestep, "
                    "targets and scene overrides"
                )
        q = self.data.qpos
        bad = int(np.argmax(~np.isfinite(q) | (np.abs(q) > 1e100)))
        raise DriverIOError(
            f"mujoco simulation state is not finite: qpos[{bad}] is {q[bad]} at "
            f"sim time {self.data.time:.4f} s; close() and open() the driver (that resets it)"
        )

    @property
    def time(self) -> float:
        """Simulation time (s) since the last reset."""
        return float(self.data.time)

    def positions(self) -> np.ndarray:
        """True joint angles (rad), joint order."""
        return self._qpos[self.qpos_adr]

    def velocities(self) -> np.ndarray:
        """True joint velocities (rad/s), joint order."""
        return self._qvel[self.dof_adr]

    # --- world quantities ------------------------------------------------------------------
    def _kinematics(self) -> None:
        # mj_step leaves positions derived from the state before its last integration; refresh.
        if self._kin_stale:
            mujoco.mj_kinematics(self.model, self.data)
            mujoco.mj_comPos(self.model, self.data)
            self._kin_stale = False

    def trunk_pose(self) -> Pose:
        """World pose of the trunk site."""
        self._kinematics()
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, self.data.site_xmat[self.trunk_site])
        return Pose(self.time, self.data.site_xpos[self.trunk_site].copy(), quat)

    def com(self) -> np.ndarray:
        """World centre of mass of the whole robot (the trunk's subtree)."""
        self._kinematics()
        return self.data.subtree_com[self.trunk_body].copy()

    def foot_positions(self) -> dict[str, np.ndarray]:
        """World position of each leg's foot site."""
        self._kinematics()
        xpos = self.data.site_xpos[self.foot_sites]
        return {leg: xpos[k].copy() for k, leg in enumerate(self.legs)}

    def snapshot(
        self, sites: np.ndarray, trunk_xmat: np.ndarray, com: np.ndarray, fresh: bool = True
    ) -> float:
        """Write the world positions of all the model's sites into ``sites`` (nsite, 3), the
        trunk site's rotation matrix into ``trunk_xmat`` (9,) and the CoM into ``com`` (3,),
        without allocating: the per-tick recording path (:attr:`trunk_site` and
        :attr:`foot_sites` say which rows are the trunk and the feet).

        ``fresh=False`` skips the kinematics pass: after a physics step the values are then those
        of the state at that step's start, ``timestep`` before :attr:`time` (``mj_step`` computed
        them, along with the contacts :meth:`contacts_into` reads). Returns the simulation time
        the values belong to.
        """
        if fresh:
            self._kinematics()
        sites[...] = self._site_xpos
        trunk_xmat[...] = self._trunk_xmat
        com[...] = self._trunk_com
        t = self.data.time
        return t - self.timestep if self._kin_stale else t

    def contacts_into(self, touching: np.ndarray) -> None:
        """Per leg (legs order), whether its foot touches the floor, into the bool array given."""
        n = self.data.ncon
        if not n:
            touching[:] = False
            return
        # Row-major pair codes index the flat table; a counting pass then says which legs appear
        # (the table's -1, "no foot", lands in the extra first bin).
        codes = self.data.contact.geom[:n] @ self._pair_stride
        np.greater(
            np.bincount(self._pair_leg_flat[codes] + 1, minlength=self._bins)[1:], 0, out=touching
        )

    def foot_contacts(self) -> dict[str, bool]:
        """Whether each foot touches the floor (contacts of the last physics step)."""
        touching = np.zeros(len(self.legs), dtype=bool)
        self.contacts_into(touching)
        return {leg: bool(touching[k]) for k, leg in enumerate(self.legs)}


def _apply_overrides(model: Any, overrides: Mapping[str, Any]) -> None:
    """Set compiled-model fields by dotted name, e.g. ``{"opt.timestep": 0.002}``."""
    for key, value in overrides.items():
        obj: Any = model
        parts = str(key).split(".")
        try:
            for part in parts[:-1]:
                obj = getattr(obj, part)
            current = getattr(obj, parts[-1])
        except AttributeError:
            raise ConfigError(
                "scene_overrides",
                str(key),
                "no such MjModel field (e.g. opt.timestep, geom_friction)",
            ) from None
        try:
            if isinstance(current, np.ndarray):
                current[...] = np.asarray(value, dtype=current.dtype)
            else:
                setattr(obj, parts[-1], value)
        except (TypeError, ValueError) as exc:
            raise ConfigError(
                "scene_overrides", str(key), f"cannot set to {value!r}: {exc}"
            ) from exc
