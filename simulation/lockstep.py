"""The onboard controller driving the simulated robot in lockstep: one tick = one control period.

Shared by `salamander walk`, `salamander eval`, training and the tests, so all of them run the same
low-level code as the robot. Time is the tick count times the period: no wall clock.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hal import compiled
from hal.drivers import mujoco_kernel
from hal.drivers.mujoco_physics import StateRecord
from hal.errors import TargetError
from hal.robot import RobotDescription, load_robot
from hal.types import Pose, Pose2D
from onboard.locomotion import kernel
from onboard.locomotion.config import LocomotionConfig
from onboard.locomotion.controller import LocomotionController
from onboard.locomotion.kinematics import LEG_ORDER
from simulation.walk_metrics import (
    ordered_polygon_margins,
    polygon_margin,
    support_margin,
    support_margins,
)
from wire.command import LocomotionCommand

CCW_LEGS = ("LF", "LH", "RH", "RF")

_plan_compiled = None


def _plan(n, ticks, period, targets, stances, t, cmd, state, q, err, stance, out, static):
    """``n`` controller ticks of robots r at times ``(ticks[r] + i) * period``, targets into
    ``targets[i, r]`` (and the gait's stance flags into ``stances[i, r]`` unless it is empty):
    the controller does not read the robot's state, so a control period's ticks can run ahead
    of its physics (compiled with the controller's kernel)."""
    for i in range(n):
        for r in range(t.shape[0]):
            t[r] = (ticks[r] + i) * period
        kernel.tick(t, cmd, state, q, err, stance, out, *static)
        for r in range(out.shape[0]):
            for j in range(out.shape[1]):
                targets[i, r, j] = out[r, j]
        if stances.shape[0] > 0:
            for r in range(stance.shape[0]):
                for j in range(stance.shape[1]):
                    stances[i, r, j] = stance[r, j]


_NO_STANCES = np.empty((0, 0, 0))


def plan_ticks(
    tick_args: tuple,
    ticks: np.ndarray,
    period: float,
    n: int,
    targets: np.ndarray,
    stances: np.ndarray | None = None,
) -> None:
    """The compiled controller's next ``n`` ticks for robots at tick counts ``ticks`` (int64,
    one per robot) into ``targets`` (n, robots, joints), in one call; ``tick_args`` are the
    kernel's arguments (times, commands, state, ... and the static configuration). ``stances``
    (n, robots, legs), if given, receives each tick's stance flags (1.0 stance, 0.0 swing)."""
    global _plan_compiled
    if _plan_compiled is None:
        kernel.load()
        _plan_compiled = compiled.jit(_plan)
    flags = _NO_STANCES if stances is None else stances
    _plan_compiled(n, ticks, period, targets, flags, *tick_args[:7], tuple(tick_args[7:]))


class LockstepRobot:
    """LocomotionController + MujocoDriver in lockstep (the fake driver advances one period per write)."""

    def __init__(
        self,
        robot: RobotDescription | str = "salamander",
        rate_hz: float = 200.0,
        locomotion: LocomotionConfig | None = None,
        **driver_kwargs: Any,
    ) -> None:
        from hal.drivers.mujoco import MujocoDriver  # simulation only; the robot never imports it

        self.robot = robot if isinstance(robot, RobotDescription) else load_robot(robot)
        if not 1.0 <= rate_hz <= 2000.0:
            raise ValueError(f"control rate {rate_hz} Hz is out of range; allowed [1, 2000] Hz")
        self.period = 1.0 / rate_hz
        self.controller = LocomotionController(self.robot, locomotion)
        self.driver = MujocoDriver(self.robot, self.period, mode="lockstep", **driver_kwargs)
        self.driver.open()
        self.driver.enable()
        self.ticks = 0

    @property
    def t(self) -> float:
        """Controller time (s): ticks times the period."""
        return self.ticks * self.period

    def reset(self, start: Pose2D | None = None) -> None:
        """Back to the home keyframe at ``start``, controller and clock reset."""
        if start is None:
            self.driver.reset()
        else:
            self.driver.reset(pose=(start.x, start.y, start.yaw))
        self.controller.reset(self.driver.read_state().position)
        self.ticks = 0

    def tick(self, cmd: LocomotionCommand) -> np.ndarray:
        """Run the controller for this tick and advance the simulation one period."""
        return self.write(self.controller.step(self.t, cmd))

    def write(self, targets: np.ndarray) -> np.ndarray:
        """Send this tick's joint targets (clamped by the driver) and advance one period; what
        was sent. :meth:`tick` without the controller, for a batch that ticks it elsewhere."""
        sent = self.driver.write_targets(targets)
        self.ticks += 1
        return sent

    def plan(self, cmd: LocomotionCommand, n: int, stance: np.ndarray | None = None) -> np.ndarray:
        """The controller's targets (n, joints) for the next ``n`` ticks with ``cmd`` held,
        ticked ahead of the physics (the controller is open loop): :meth:`walk` sends them.
        ``stance`` (n, 4), if given, receives each tick's stance flags (LEG_ORDER, 1.0 stance)."""
        c = self.controller
        if c.kernel != "compiled":
            rows = []
            for i in range(n):
                rows.append(c.step((self.ticks + i) * self.period, cmd))
                if stance is not None:
                    stance[i] = c.stance
            return np.array(rows)
        c.load_command(cmd)
        targets = np.empty((n, 1, len(self.driver.joint_names)))
        flags = None if stance is None else stance.reshape(n, 1, stance.shape[-1])
        plan_ticks(c._tick_args(), np.array([self.ticks]), self.period, n, targets, flags)
        c.invalidate_status()
        return targets[:, 0]

    def walk(
        self,
        targets: np.ndarray,
        read: np.ndarray,
        trunk_xpos: np.ndarray,
        trunk_xmat: np.ndarray,
        record: StateRecord | None = None,
    ) -> np.ndarray:
        """Send planned ``targets`` (n, joints), one tick each, as :meth:`write` would one by
        one; after each tick whose ``read`` flag is set, the trunk site's world position and
        rotation matrix into that row of ``trunk_xpos`` (n, 3) and ``trunk_xmat`` (n, 9), and
        after every tick its state into ``record`` if given (as ``Simulation.record``)."""
        core = self.driver.sim
        before = core.steps
        try:
            sent = self.driver.write_sequence(targets, read, trunk_xpos, trunk_xmat, record)
        except TargetError:
            self.ticks += (core.steps - before) // self.driver.substeps
            raise
        self.ticks += targets.shape[0]
        return sent

    def run(self, cmd: LocomotionCommand, seconds: float) -> None:
        """Hold ``cmd`` for ``seconds`` of simulated time."""
        for _ in range(round(seconds / self.period)):
            self.tick(cmd)

    def trunk_pose(self) -> Pose:
        """World pose of the trunk (the mocap mock publishes this)."""
        return self.driver.trunk_pose()

    def stance_margin(self) -> float:
        """CoM margin (m) inside the polygon of the feet in stance (per the gait schedule), from
        the simulated foot and CoM positions; negative outside."""
        feet = self.driver.foot_positions()
        com = self.driver.com()
        stance = dict(zip(LEG_ORDER, self.controller.status.stance.tolist(), strict=True))
        # Feet in counter-clockwise order around the body; with at most one foot lifted the
        # polygon stays convex, so no hull is needed on this per-tick path.
        poly = [(float(feet[leg][0]), float(feet[leg][1])) for leg in CCW_LEGS if stance[leg]]
        return polygon_margin(float(com[0]), float(com[1]), poly)

    def contact_margin(self) -> float:
        """CoM margin (m) inside the polygon of the feet physically touching the floor."""
        feet = self.driver.foot_positions()
        touching = self.driver.foot_contacts()
        return support_margin(self.driver.com(), [feet[leg] for leg in LEG_ORDER if touching[leg]])

    def close(self) -> None:
        """Close the driver (torque off)."""
        self.driver.close()

    def __enter__(self) -> LockstepRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class WalkRecorder:
    """A lockstep walk's per-tick record in preallocated arrays, margins computed at the end.

    Each tick stores the trunk pose, the feet, the CoM and the gait's stance flags (no Python
    objects per tick); every ``contact_every``-th tick also the physical foot contacts, which
    cost more to read. The support margins of all ticks are then computed in one vectorised
    pass.

    :meth:`walk` plans many ticks at once and runs and records them in one driver call
    (:attr:`planned`; one compiled call each when the controller's kernel and the driver's
    compiled periods are available), else goes tick by tick (:meth:`record` after each
    :meth:`LockstepRobot.tick`); both store the same values.

    Positions are those ``mj_step`` computed at the start of the tick's last physics step (its
    contacts belong to that state too), so recording adds no kinematics pass: each sample is an
    exact state of the walk, one physics timestep before the tick's end, and :attr:`t` says when.
    """

    def __init__(self, sim: LockstepRobot, ticks: int, contact_every: int = 4) -> None:
        core = sim.driver.sim
        self.sim = sim
        self._core = core
        self.state = StateRecord(ticks, core.model.nsite, len(core.legs), contact_every)
        self.contact_every = contact_every
        self._to_leg_order = [core.legs.index(leg) for leg in LEG_ORDER]
        self._picked = np.concatenate(([core.trunk_site], core.foot_sites))
        self._stance = np.empty((ticks, 4))
        #: Whether :meth:`walk` plans its ticks and sends them in one call (by default when that
        #: call is compiled), else goes tick by tick.
        self.planned = (
            sim.controller.kernel == "compiled"
            and mujoco_kernel.AVAILABLE
            and core.records_compiled
            and sim.driver.step_hook is None
            and not sim.driver.viewing
        )
        if self.planned:
            # Load the compiled code now, so the walk's own timing does not include it.
            self.walk(LocomotionCommand(), 0)

    @property
    def n(self) -> int:
        """Ticks recorded so far."""
        return self.state.n

    def record(self) -> None:
        """Store the state after the tick just run (the tick-by-tick path)."""
        self._stance[self.state.n] = self.sim.controller.stance
        self._core.record(self.state)

    def walk(self, cmd: LocomotionCommand, n: int) -> None:
        """Run and record ``n`` ticks holding ``cmd``: planned at once and sent in one call when
        :attr:`planned`, else tick by tick."""
        sim, k = self.sim, self.state.n
        if not self.planned:
            for _ in range(n):
                sim.tick(cmd)
                self.record()
            return
        targets = sim.plan(cmd, n, self._stance[k : k + n])
        sim.walk(targets, np.zeros(n, bool), np.empty((n, 3)), np.empty((n, 9)), self.state)

    @property
    def t(self) -> np.ndarray:
        """Simulation time (s) of each recorded state (n,)."""
        return self.state.t[: self.n]

    @property
    def com(self) -> np.ndarray:
        """World centre of mass of the robot (n, 3)."""
        return self.state.com[: self.n]

    @property
    def stance(self) -> np.ndarray:
        """The gait's stance flags (n, 4), LEG_ORDER, 1.0 in stance."""
        return self._stance[: self.n]

    @property
    def contacts(self) -> np.ndarray:
        """Per contact sample (every ``contact_every``-th tick), whether each foot touches the
        floor (samples, 4), LEG_ORDER."""
        rows = (self.n + self.contact_every - 1) // self.contact_every
        return self.state.contacts[:rows][:, self._to_leg_order]

    @property
    def position(self) -> np.ndarray:
        """World trunk site positions (n, 3)."""
        return self.state.sites[: self.n, self._picked[0]]

    def quaternions(self) -> np.ndarray:
        """World trunk site orientations (n, 4), w first."""
        return self.state.quat[: self.n]

    @property
    def feet(self) -> np.ndarray:
        """World foot positions (n, 4, 3), LEG_ORDER."""
        return self.state.sites[: self.n][:, self._picked[1:][self._to_leg_order]]

    def stance_margins(self) -> np.ndarray:
        """Per tick, the CoM margin (m) inside the polygon of the feet in stance by the gait."""
        ccw = [LEG_ORDER.index(leg) for leg in CCW_LEGS]
        feet = self.feet[:, ccw, :2]
        return ordered_polygon_margins(self.com[:, :2], feet, self.stance[:, ccw] > 0.5)

    def contact_margins(self) -> np.ndarray:
        """Per contact sample, the CoM margin (m) inside the feet physically touching the floor."""
        ccw = [LEG_ORDER.index(leg) for leg in CCW_LEGS]
        rows = np.arange(0, self.n, self.contact_every)
        touching = self.contacts[:, ccw]
        feet = self.feet[rows][:, ccw, :2]
        return support_margins(self.com[rows, :2], feet, touching)
