"""The ``mujoco`` driver: a simulated robot behind the real driver interface.

The MJCF position actuators emulate the servos' position loop (gain, torque limit, damping,
armature); targets act after a configurable command latency. Two modes:

- ``lockstep``: every ``write_targets()`` advances the physics by exactly one control period, as
  fast as the CPU allows; ``advance(seconds)`` lets time pass without a new target.
- ``realtime``: a background thread steps the physics at absolute ``time.perf_counter`` deadlines
  (no drift) under a lock; writes only set targets, reads copy the state under the lock. Physics
  runs from ``open()``, so with torque off the robot sags on its joint damping, as a real one does.

``joint_offsets`` / ``joint_directions`` model miscalibrated servos: the reading is
``direction * true_angle + offset`` and commands are mapped inversely, so a calibration procedure
has something to discover.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np

from hal.clamp import MAX_ABS_TARGET_RAD
from hal.driver import Driver
from hal.drivers import mujoco_kernel
from hal.drivers.mujoco_physics import Scale, Simulation, StateRecord
from hal.errors import DriverIOError, LifecycleError, TargetError
from hal.robot import RobotDescription
from hal.types import DriverState, JointState, Pose
from typedconfig import ConfigError

log = logging.getLogger(__name__)

MODES = ("lockstep", "realtime")
#: realtime mode drops its backlog (rather than sprinting to catch up) when this far behind (s)
MAX_LAG = 0.1
VIEWER_PERIOD = 1.0 / 60.0

StepHook = Callable[[Any, Any], None]


class MujocoDriver(Driver):
    """Simulated salamander on MuJoCo, in lockstep or real time (see the module docstring)."""

    name = "mujoco"

    def __init__(
        self,
        robot: RobotDescription | str = "salamander",
        period: float = 0.005,
        mode: str = "lockstep",
        latency: float = 0.0,
        joint_offsets: Mapping[str, float] | None = None,
        joint_directions: Mapping[str, int] | None = None,
        scene_overrides: Mapping[str, Any] | None = None,
        seed: int = 0,
        viewer: bool = False,
        step_hook: StepHook | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(robot, period, **kwargs)
        if mode not in MODES:
            raise ConfigError("mujoco driver", "mode", f"{mode!r} is not one of {', '.join(MODES)}")
        self.mode = mode
        self._sim = Simulation(self.robot, latency, scene_overrides, seed)
        self._substeps = self._sim.substeps(self.period)
        self._offset = self._per_joint(joint_offsets, 0.0, "joint_offsets")
        self._direction = self._per_joint(joint_directions, 1.0, "joint_directions")
        if not np.all(np.abs(self._direction) == 1.0):
            bad = self.joint_names[int(np.flatnonzero(np.abs(self._direction) != 1.0)[0])]
            raise ConfigError("mujoco driver", f"joint_directions.{bad}", "must be +1 or -1")
        self._refresh_identity()
        self.step_hook = step_hook
        self._want_viewer = viewer
        self._viewer: Any = None
        self._viewer_sync = 0.0
        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._thread_error: BaseException | None = None
        self._faults: list[str] = []
        #: realtime mode: how often the physics thread fell more than MAX_LAG behind
        self.overruns = 0
        self._limits_of: object = None  # the clamp whose limits _limits holds
        self._limits = np.zeros((3, len(self.joint_names)))

    def _per_joint(
        self, values: Mapping[str, float] | None, default: float, what: str
    ) -> np.ndarray:
        arr = np.full(len(self.joint_names), default)
        for joint, value in (values or {}).items():
            if joint not in self.joint_names:
                raise ConfigError(
                    "mujoco driver",
                    f"{what}.{joint}",
                    f"unknown joint; known joints: {', '.join(self.joint_names)}",
                )
            arr[self.joint_names.index(joint)] = float(value)
        if not np.isfinite(arr).all():
            raise ConfigError("mujoco driver", what, "values must be finite")
        return arr

    # --- read access for tests and tools -----------------------------------------------------
    @property
    def model(self) -> Any:
        """The compiled ``mujoco.MjModel`` (hold ``locked()`` while touching it in realtime mode)."""
        return self._sim.model

    @property
    def data(self) -> Any:
        """The live ``mujoco.MjData`` (hold ``locked()`` while touching it in realtime mode)."""
        return self._sim.data

    @property
    def sim(self) -> Simulation:
        """The simulation core (model, servo loop, delay line)."""
        return self._sim

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the physics lock: the realtime thread does not step while inside (re-entrant)."""
        with self._lock:
            yield

    @property
    def sim_time(self) -> float:
        """Simulation time (s) since the last reset."""
        with self._lock:
            return self._sim.time

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return self._substeps

    @property
    def viewing(self) -> bool:
        """Whether the MuJoCo viewer is open (its periods then go through the per-write path)."""
        return self._viewer is not None

    @property
    def latency(self) -> float:
        """The command latency in effect (s), possibly randomized."""
        return self._sim.latency

    def trunk_pose(self) -> Pose:
        """World pose of the trunk site; ``t`` is the simulation time."""
        with self._lock:
            return self._sim.trunk_pose()

    def com(self) -> np.ndarray:
        """World centre of mass of the whole robot (m)."""
        with self._lock:
            return self._sim.com()

    def foot_contacts(self) -> dict[str, bool]:
        """Per leg, whether its foot touches the floor."""
        with self._lock:
            return self._sim.foot_contacts()

    def foot_positions(self) -> dict[str, np.ndarray]:
        """Per leg, the world position of its foot site (m)."""
        with self._lock:
            return self._sim.foot_positions()

    # --- simulation control ------------------------------------------------------------------
    def reset(self, keyframe: str = "home", pose: tuple[float, float, float] | None = None) -> None:
        """Reset to a keyframe (trunk at ``pose`` = x, y, yaw if given), applying randomization."""
        with self._lock:
            self._sim.reset(keyframe, pose)
            self._faults.clear()
            if self._sim.torque:
                self._sim.hold()
        if self.state is DriverState.ENABLED:
            # The base class rate-limits from its last target; start that from the new pose.
            self._last_target = np.clip(
                self._to_servo(self._sim.positions()), self.clamp.lower, self.clamp.upper
            )

    def randomize(
        self,
        friction_scale: Scale = 1.0,
        mass_scale: Scale = 1.0,
        kp_scale: Scale = 1.0,
        latency: Scale | None = None,
    ) -> None:
        """Domain randomization applied from the next ``reset()``: values or (low, high) ranges."""
        with self._lock:
            self._sim.randomize(friction_scale, mass_scale, kp_scale, latency)

    def advance(self, seconds: float) -> None:
        """Lockstep only: let ``seconds`` (whole control periods) pass without a new target."""
        if self.mode != "lockstep":
            raise LifecycleError(
                "advance() is for lockstep mode; in realtime mode time passes by itself"
            )
        if self.state is DriverState.CLOSED:
            raise LifecycleError(f"{self.name} driver: advance() needs open(); it is closed")
        periods = round(seconds / self.period)
        for _ in range(periods):
            self._guard(self._step_period)

    def write_sequence(
        self,
        targets: np.ndarray,
        read: np.ndarray,
        trunk_xpos: np.ndarray,
        trunk_xmat: np.ndarray,
        record: StateRecord | None = None,
    ) -> np.ndarray:
        """Lockstep only: :meth:`write_targets` for each row of ``targets`` (n, joints) in turn,
        one control period each; returns what was sent (n, joints).

        After each row whose ``read`` flag (n,) is set, the trunk site's world position and
        rotation matrix go into that row of ``trunk_xpos`` (n, 3) and ``trunk_xmat`` (n, 9), so
        a caller sampling the pose at some ticks needs no call per tick; with ``record``, every
        row's state goes into it (as ``Simulation.record`` after each write). Clamping,
        counters, errors and physics are those of the writes one by one: a refused row raises
        after the rows before it have run.
        """
        if self.mode != "lockstep":
            raise LifecycleError("write_sequence() is for lockstep mode")
        if self.state is not DriverState.ENABLED:
            self._require(DriverState.ENABLED, "write_sequence")
        n = targets.shape[0]
        sent = np.empty((n, len(self.joint_names)))
        if (
            self.step_hook is None
            and self._viewer is None
            and mujoco_kernel.AVAILABLE
            and (record is None or self._sim.records_compiled)
        ):
            self._guard(self._write_compiled, targets, sent, read, trunk_xpos, trunk_xmat, record)
            return sent
        clamp, counters, names = self.clamp, self.counters, self.joint_names
        prev, refused = self._last_target, None
        for i in range(n):
            try:
                changed = clamp.limit(targets[i], prev, self.period, sent[i])
            except TargetError as exc:
                refused, n = exc, i
                break
            if changed:
                pos, rate = clamp.position_clamped, clamp.rate_clamped
                counters.position += int(np.count_nonzero(pos))
                counters.rate += int(np.count_nonzero(rate))
                for j in np.flatnonzero(pos | rate):
                    counters.per_joint[names[j]] += 1
            prev = sent[i]
        if n:
            if self.step_hook is not None or self._viewer is not None:
                self._write_rows(sent[:n], read, trunk_xpos, trunk_xmat, record)
            else:
                true_targets = sent[:n] if self._identity else self._to_true(sent[:n])
                self._guard(self._run_rows, true_targets, read, trunk_xpos, trunk_xmat, record)
            self._last_target = sent[n - 1]
        if refused is not None:
            raise refused
        return sent

    def _write_compiled(self, targets, sent, read, trunk_xpos, trunk_xmat, record) -> None:
        if self._thread_error is not None:
            self._raise_thread_error()
        c = self.clamp
        if self._limits_of is not c:
            self._limits = np.array((c.lower, c.upper, c.max_speed), dtype=float)
            self._limits_of = c
        targets = np.ascontiguousarray(targets, dtype=float)
        counts = np.zeros((3, len(self.joint_names)), dtype=np.int64)
        with self._lock:
            status, rows = self._sim.run_clamped(
                targets,
                self._substeps,
                self._last_target,
                self._limits,
                self.period,
                MAX_ABS_TARGET_RAD,
                sent,
                counts,
                (self._identity, self._direction, self._offset),
                read,
                trunk_xpos,
                trunk_xmat,
                record,
            )
        if counts[2].any():
            c = self.counters
            c.position += int(counts[0].sum())
            c.rate += int(counts[1].sum())
            for j in np.flatnonzero(counts[2]).tolist():
                c.per_joint[self.joint_names[j]] += int(counts[2, j])
        if rows:
            self._last_target = sent[rows - 1]
        if status == mujoco_kernel.REFUSED:
            self.clamp.check_finite(targets[rows])  # raises, naming the joints
        if status == mujoco_kernel.DIVERGED:
            self._sim.check()

    def _run_rows(self, true_targets, read, trunk_xpos, trunk_xmat, record) -> None:
        if self._thread_error is not None:
            self._raise_thread_error()
        with self._lock:
            self._sim.run(true_targets, self._substeps, read, trunk_xpos, trunk_xmat, record)

    def _write_rows(self, sent, read, trunk_xpos, trunk_xmat, record) -> None:
        # With a step hook or a viewer, each period goes through the per-write path.
        for i in range(sent.shape[0]):
            self._guard(self._write, sent[i])
            if record is not None:
                with self._lock:
                    self._sim.record(record)
            if read[i]:
                with self._lock:
                    self._sim.trunk_pose()  # the kinematics pass of this state
                    trunk_xpos[i] = self._sim.data.site_xpos[self._sim.trunk_site]
                    trunk_xmat[i] = self._sim.data.site_xmat[self._sim.trunk_site]

    def inject_fault(self, joint: str, message: str) -> None:
        """Make the next read report a servo fault on ``joint`` (tests the FAULT path)."""
        if joint not in self.joint_names:
            raise ValueError(
                f"unknown joint {joint!r}; known joints: {', '.join(self.joint_names)}"
            )
        with self._lock:
            self._faults.append(f"{joint}: {message}")

    # --- calibration error model -------------------------------------------------------------
    def set_joint_offsets(self, offsets: Mapping[str, float]) -> None:
        """Replace the injected zero offsets (rad; unnamed joints get 0), e.g. per training episode."""
        arr = self._per_joint(offsets, 0.0, "joint_offsets")
        with self._lock:
            self._offset = arr
            self._refresh_identity()

    def _refresh_identity(self) -> None:
        # The calibrated case skips the per-tick mapping entirely (hot path at 200 Hz).
        self._identity = not (self._offset.any() or (self._direction != 1.0).any())

    def _to_servo(self, true_angle: np.ndarray) -> np.ndarray:
        return true_angle if self._identity else self._direction * true_angle + self._offset

    def _to_true(self, command: np.ndarray) -> np.ndarray:
        # direction is +-1, so it is its own inverse
        return command if self._identity else self._direction * (command - self._offset)

    # --- backend hooks -----------------------------------------------------------------------
    def _open(self) -> None:
        with self._lock:
            self._sim.set_torque(False)
            self._sim.reset()
            self._faults.clear()
        self._thread_error = None
        if self._want_viewer:
            self._open_viewer()
        if self.mode == "realtime":
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="mujoco-physics", daemon=True)
            self._thread.start()

    def _enable(self) -> None:
        with self._lock:
            self._sim.hold()
            self._sim.set_torque(True)

    def _disable(self) -> None:
        with self._lock:
            self._sim.set_torque(False)

    def _close(self) -> None:
        thread, self._thread = self._thread, None
        if thread is not None:
            self._stop.set()
            thread.join()
        if self._viewer is not None:
            viewer, self._viewer = self._viewer, None
            viewer.close()

    def _write(self, targets: np.ndarray) -> None:
        if self._thread_error is not None:
            self._raise_thread_error()
        true_targets = targets if self._identity else self._to_true(targets)
        with self._lock:
            self._sim.command(true_targets)
            if self.mode == "lockstep":  # one period per write, under the same lock
                self._sim.advance(self._substeps)
                if self.step_hook is not None:
                    self.step_hook(self._sim.model, self._sim.data)
        if self._viewer is not None:
            self._sync_viewer()

    def _read(self) -> JointState:
        self._raise_thread_error()
        with self._lock:
            sim = self._sim
            sim.check()
            pos = self._to_servo(sim.positions())
            vel = sim.velocities()
            if not self._identity:
                vel = self._direction * vel
            faults: tuple[str, ...] = ()
            if self._faults:
                faults = tuple(self._faults)
                self._faults.clear()
            return JointState(sim.time, pos, vel, faults)

    # --- stepping ------------------------------------------------------------------------------
    def _step_period(self) -> None:
        with self._lock:
            self._sim.advance(self._substeps)
            if self.step_hook is not None:
                self.step_hook(self._sim.model, self._sim.data)
        if self._viewer is not None:
            self._sync_viewer()

    def _run(self) -> None:
        deadline = time.perf_counter()
        try:
            while not self._stop.is_set():
                self._step_period()
                deadline += self.period
                delay = deadline - time.perf_counter()
                if delay > 0.0:
                    self._stop.wait(delay)
                elif delay < -MAX_LAG:
                    self.overruns += 1
                    deadline = time.perf_counter()
        except Exception as exc:  # carried over to the caller's thread by the next read or write
            self._thread_error = exc
            log.error("mujoco physics thread stopped: %s", exc)

    def _raise_thread_error(self) -> None:
        err = self._thread_error
        if err is not None:
            if isinstance(err, DriverIOError):
                raise DriverIOError(str(err)) from err
            raise DriverIOError(f"mujoco physics thread stopped: {err!r}") from err

    # --- viewer --------------------------------------------------------------------------------
    def _open_viewer(self) -> None:
        try:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self._sim.model, self._sim.data)
        except (ImportError, RuntimeError) as exc:
            log.warning("mujoco viewer unavailable (%s); running without it", exc)
            self._viewer = None

    def _sync_viewer(self) -> None:
        now = time.perf_counter()
        if now - self._viewer_sync < VIEWER_PERIOD:
            return
        self._viewer_sync = now
        if not self._viewer.is_running():
            return
        with self._lock:
            self._viewer.sync()
