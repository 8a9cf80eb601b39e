"""The low-level locomotion controller: (t, command) -> 19 joint targets (paper Section IV).

Pure: time is an argument and nothing here does I/O. The applied command ramps toward the
requested one at bounded rates, and the gait starts and stops through an activity blend, so a
command change never makes the joint targets jump.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from hal.robot import RobotDescription
from onboard.locomotion import kernel
from onboard.locomotion.config import LocomotionConfig, load_locomotion_config
from onboard.locomotion.gait import IS_LEFT, BodyShift, foot_offset, leg_phases
from onboard.locomotion.ik import LegIK
from onboard.locomotion.kernel import STATE_SIZE
from onboard.locomotion.kinematics import LEG_ORDER, LegKinematics
from onboard.locomotion.spine import SpineOscillator
from wire.command import LocomotionCommand

#: Environment variable choosing the tick implementation (see :data:`KERNELS`).
KERNEL_ENV = "SALAMANDER_LOCOMOTION_KERNEL"
#: "auto": compiled when numba is installed, else Python; "compiled": numba or an error;
#: "python": the pure-Python reference.
KERNELS = ("auto", "compiled", "python")


def resolve_kernel(choice: str | None = None) -> str:
    """The tick implementation to use ("compiled" or "python") for ``choice`` or $KERNEL_ENV."""
    name = choice if choice is not None else os.environ.get(KERNEL_ENV, "auto")
    if name not in KERNELS:
        raise ValueError(
            f"locomotion kernel {name!r} (argument or ${KERNEL_ENV}) is not one of "
            f"{', '.join(KERNELS)}"
        )
    if name == "auto":
        return "compiled" if kernel.AVAILABLE else "python"
    if name == "compiled" and not kernel.AVAILABLE:
        raise ValueError(
            "locomotion kernel 'compiled' needs numba: pip install 'salamander-stack[fast]' "
            f"(or set ${KERNEL_ENV}=python)"
        )
    return name


#: ControllerBatch array name -> the controller attribute it replaces
_BOUND = {
    "state": "_state",
    "q": "_q_arr",
    "err": "_err",
    "stance": "_stance",
    "out": "_out",
    "t": "_t_arr",
    "cmd": "_cmd_arr",
}


def _toward(current: float, target: float, max_delta: float) -> float:
    return current + min(max(target - current, -max_delta), max_delta)


@dataclass(frozen=True)
class ControllerStatus:
    """What the last tick did: gait phase, blend, applied command, IK flags."""

    phase: float
    activity: float
    applied: LocomotionCommand
    stance: np.ndarray
    ik_error_m: np.ndarray
    unreachable: np.ndarray


class LocomotionController:
    """Gait + foot trajectories + DLS IK + spine oscillator, for one robot description."""

    def __init__(
        self,
        robot: RobotDescription,
        cfg: LocomotionConfig | None = None,
        kinematics: LegKinematics | None = None,
        kernel: str | None = None,
    ) -> None:
        self.robot = robot
        self.cfg = cfg if cfg is not None else load_locomotion_config(robot)
        self.kin = kinematics if kinematics is not None else LegKinematics(robot)
        self.ik = LegIK(self.kin, self.cfg.ik)
        self.spine = SpineOscillator(self.cfg.spine)
        self.spine_idx = np.array([robot.index(n) for n in robot.spec.spine])
        self.leg_idx = self.kin.index.joint_idx
        self.q_home = robot.home_qpos(self.kin.model)
        self.home_legs = self.kin.home_legs()
        self.nominal_feet, _ = self.kin.forward(self.home_legs, jacobian=False)
        self.nominal_feet = self.nominal_feet.copy()
        feet_trunk = (self.nominal_feet + self.kin._girdle_pos)[:, :2]
        self._foot_x = feet_trunk[:, 0].tolist()
        left = np.array(IS_LEFT)
        self._track = float(feet_trunk[left, 1].mean() - feet_trunk[~left, 1].mean())
        self.body_shift = BodyShift([tuple(p) for p in feet_trunk.tolist()], self.cfg.gait)
        self._nominal = self.nominal_feet.tolist()
        # Where each of the 19 joints comes from: ("spine", i) or ("leg", k, j).
        source: list[tuple[int, ...]] = [()] * len(robot.joint_names)
        for i, idx in enumerate(self.spine_idx.tolist()):
            source[idx] = (i,)
        for k in range(4):
            for j in range(4):
                source[int(self.leg_idx[k, j])] = (k, j)
        if any(len(s) == 0 for s in source):
            raise ValueError("every joint must be a spine joint or a leg joint")
        self._source = source
        # The compiled path's state (one robot: leading axis of length 1), reset in place so a
        # ControllerBatch can hold it as one row of its arrays.
        self._state = np.zeros((1, STATE_SIZE))
        self._q_arr = np.zeros((1, 4, 4))
        self._err = np.zeros((1, 4))
        self._stance = np.ones((1, 4))
        self._out = np.zeros((1, len(source)))
        self._t_arr = np.zeros(1)
        self._cmd_arr = np.zeros((1, 3))
        self.kernel = resolve_kernel(kernel)
        self._compiled_args = self._pack() if self.kernel == "compiled" else ()
        self.reset()
        if self.kernel == "compiled":
            self._warm_up()

    def _pack(self) -> tuple:
        """The kernel's static arguments: configuration and kinematic chain as arrays."""
        g, ik, r = self.cfg.gait, self.cfg.ik, self.cfg.ramp
        params = np.zeros(kernel.PARAM_SIZE)
        params[kernel.P_FREQ] = g.frequency_hz
        params[kernel.P_DUTY] = g.duty_factor
        params[kernel.P_LIFT] = g.lift_height_m
        params[kernel.P_TURN_SWEEP] = g.turn_sweep
        params[kernel.P_TRACK] = self._track
        params[kernel.P_STRIDE_RATE] = r.stride_rate_mps
        params[kernel.P_SPINE_RATE] = r.spine_rate_radps
        params[kernel.P_ACTIVITY_RATE] = r.activity_rate
        params[kernel.P_DAMPING] = ik.damping
        params[kernel.P_SINGULAR] = ik.singular_threshold
        params[kernel.P_POSTURE_GAIN] = ik.posture_gain
        params[kernel.P_STEP_MAX] = ik.max_step_rad
        params[kernel.P_ITERATIONS] = ik.iterations
        c = self.kin.chain()
        return (
            params,
            np.array([g.phase_offsets[leg] for leg in LEG_ORDER]),
            np.array(IS_LEFT),
            np.array(self.body_shift._coef),
            np.array(self._nominal),
            np.array(self._foot_x),
            np.array(self.ik.lower, dtype=float),
            np.array(self.ik.upper, dtype=float),
            np.array(self.ik.posture, dtype=float),
            np.array(self.spine.amplitudes),
            np.array(self.spine.phases),
            np.array(self.spine.weights),
            self.spine_idx.astype(np.int64),
            np.asarray(self.leg_idx, dtype=np.int64),
            c.kind,
            c.joint,
            c.vec,
            c.mat,
            c.axis,
            c.count,
            c.qpos0,
            c.site,
        )

    def _tick_args(self) -> tuple:
        return (
            self._t_arr,
            self._cmd_arr,
            self._state,
            self._q_arr,
            self._err,
            self._stance,
            self._out,
            *self._compiled_args,
        )

    def _warm_up(self) -> None:
        # Compile (or load the cached machine code) now, not on the first real-time tick.
        kernel.load()
        state, q = self._state.copy(), self._q_arr.copy()
        self._tick = kernel.tick
        kernel.tick(
            np.zeros(1),
            np.zeros((1, 3)),
            state,
            q,
            np.zeros((1, 4)),
            np.zeros((1, 4)),
            np.zeros((1, len(self._source))),
            *self._compiled_args,
        )
        self._all_args = self._tick_args()
        self._tick = kernel.entry(kernel.tick, self._all_args)

    def _assemble(self, spine: list[float], legs: list[list[float]]) -> list[float]:
        return [spine[s[0]] if len(s) == 1 else legs[s[0]][s[1]] for s in self._source]

    @property
    def limits(self):
        """The command ranges this controller accepts."""
        return self.cfg.limits

    def reset(self, q: np.ndarray | None = None) -> None:
        """Forget the applied command and gait blend; warm-start the IK from ``q`` (19,) or home."""
        self._applied = LocomotionCommand()
        self._activity = 0.0
        self._t_last: float | None = None
        self._last_cmd: LocomotionCommand | None = None
        self._last_clipped = LocomotionCommand()
        self._q_legs = (
            self.home_legs if q is None else np.asarray(q, float)[self.leg_idx]
        ).tolist()
        self._status: ControllerStatus | None = ControllerStatus(
            0.0, 0.0, self._applied, np.ones(4, bool), np.zeros(4), np.zeros(4, bool)
        )
        self._state[:] = 0.0
        self._q_arr[0] = self._q_legs
        self._err[:] = 0.0
        self._stance[:] = 1.0
        self._out[:] = 0.0
        self._t_arr[:] = 0.0
        self._cmd_arr[:] = 0.0

    def bind(self, arrays: dict[str, np.ndarray]) -> None:
        """Keep the compiled path's state in rows of larger arrays (a :class:`ControllerBatch`'s):
        ``arrays`` maps "state", "q", "err", "stance", "out", "t", "cmd" to (1, ...) views, which
        take over the current values."""
        for name, attr in _BOUND.items():
            view = arrays[name]
            view[...] = getattr(self, attr)
            setattr(self, attr, view)
        if self.kernel == "compiled":
            # The views replace arrays the tick's entry was taken for: take it again.
            self._all_args = self._tick_args()
            self._tick = kernel.entry(kernel.tick, self._all_args)

    def load_command(self, cmd: LocomotionCommand) -> None:
        """Clip ``cmd`` into the compiled path's command row (cached: commands change at the
        high-level rate, not per tick)."""
        if cmd is not self._last_cmd:
            self._last_cmd, c = cmd, self.cfg.limits.clip(cmd)
            self._last_clipped = c
            self._cmd_arr[0, 0], self._cmd_arr[0, 1], self._cmd_arr[0, 2] = c.left, c.right, c.spine

    @property
    def status(self) -> ControllerStatus:
        """What the last tick did (built on demand from the compiled path's state)."""
        if self._status is None:
            st = self._state[0]
            e = self._err[0].copy()
            self._status = ControllerStatus(
                float(st[kernel.S_PHASE]),
                float(st[kernel.S_ACTIVITY]),
                LocomotionCommand(
                    float(st[kernel.S_LEFT]), float(st[kernel.S_RIGHT]), float(st[kernel.S_SPINE])
                ),
                self._stance[0] > 0.5,
                e,
                e > max(self.cfg.ik.tolerance_m, 1e-3),
            )
        return self._status

    def invalidate_status(self) -> None:
        """Drop the cached status (a batch ticked this controller's row)."""
        self._status = None

    @property
    def stance(self) -> np.ndarray:
        """Per leg (LEG_ORDER), 1.0 in stance and 0.0 in swing at the last tick (live, no copy)."""
        if self.kernel == "compiled":
            return self._stance[0]
        return self.status.stance.astype(float)

    def _ramp(self, cmd: LocomotionCommand, dt: float) -> None:
        r = self.cfg.ramp
        a = self._applied
        self._applied = LocomotionCommand(
            _toward(a.left, cmd.left, r.stride_rate_mps * dt),
            _toward(a.right, cmd.right, r.stride_rate_mps * dt),
            _toward(a.spine, cmd.spine, r.spine_rate_radps * dt),
        )
        a = self._applied
        moving = max(abs(a.left), abs(a.right)) > 1e-6
        want = 1.0 if (not cmd.is_stop or moving) else 0.0
        self._activity = _toward(self._activity, want, r.activity_rate * dt)

    def step(self, t: float, cmd: LocomotionCommand) -> np.ndarray:
        """Joint targets (19,) in robot.yaml order for time ``t`` (s) and ``cmd`` (clipped)."""
        if self.kernel == "python":
            return self._step_python(t, cmd)
        self.load_command(cmd)
        self._t_arr[0] = t
        self._tick(*self._all_args)
        self._status = None
        return self._out[0].copy()

    def _step_python(self, t: float, cmd: LocomotionCommand) -> np.ndarray:
        # The reference implementation: the compiled kernel repeats this arithmetic in order.
        dt = 0.0 if self._t_last is None else max(t - self._t_last, 0.0)
        self._t_last = t
        if cmd is not self._last_cmd:  # commands change at the high-level rate, not per tick
            self._last_cmd, self._last_clipped = cmd, self.cfg.limits.clip(cmd)
        self._ramp(self._last_clipped, dt)
        g = self.cfg.gait
        phase = g.frequency_hz * t
        lp = leg_phases(phase, g)
        a = self._applied
        lift = g.lift_height_m * self._activity
        sx, sy = self.body_shift(phase)
        sx, sy = sx * self._activity, sy * self._activity
        # A stride difference means a body rotation per stride of (right - left) / track; each
        # foot's sweep gets the matching sideways part (ω × r), so the feet follow the arc
        # instead of dragging sideways (skid-steering).
        turn = (a.right - a.left) / self._track * g.turn_sweep
        rows, stance = [], []
        for k in range(4):
            u, dz, st = foot_offset(lp[k], 1.0, lift, g.duty_factor)
            nx, ny, nz = self._nominal[k]
            length = a.left if IS_LEFT[k] else a.right
            rows.append((nx + u * length - sx, ny + u * turn * self._foot_x[k] - sy, nz + dz))
            stance.append(st)
        q_legs = self._q_legs
        for _ in range(self.cfg.ik.iterations):
            q_legs, err, _damped = self.ik.update(q_legs, rows)
        self._q_legs = q_legs
        # One flat list in robot.yaml order, then a single array: cheaper than fancy indexing.
        flat = self._assemble(self.spine.angles(phase, a.spine, self._activity), q_legs)
        q = np.array(flat)
        e = np.array(err)
        self._status = ControllerStatus(
            phase % 1.0,
            self._activity,
            a,
            np.array(stance),
            e,
            e > max(self.cfg.ik.tolerance_m, 1e-3),
        )
        return q
