"""A gamepad mapping (YAML) and the pure logic that turns input events into commands.

The mapping file has two sections (see ``default.yaml``):

- ``axes``: ``stride``, ``turn`` and ``spine``, each ``{code, min, max, invert, deadzone,
  scale}``: ``code`` an ``ABS_*`` name, ``min < max`` the raw range, ``deadzone`` in [0, 0.9) of
  half the range, ``scale`` in (0, 1] the fraction of the limit a full deflection reaches.
  Full stride deflection reaches the robot's stride limit, full turn ``scale`` x half the stride
  range (left minus right), full spine the spine limit (robot.yaml ``locomotion.limits``).
- ``buttons``: ``deadman`` (must be held to walk; released: STOP), ``estop``, ``arm``,
  ``reset``: ``BTN_*`` names, all different.

Pressing ``estop``, ``arm`` or ``reset`` makes a request; holding does not repeat it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from offboard.gamepad.evdev import ABS_CODES, EV_ABS, EV_KEY, KEY_CODES, InputEvent
from typedconfig import ConfigError, load_section, read_yaml

DEFAULT_MAP = Path(__file__).with_name("default.yaml")
REQUESTS = ("estop", "arm", "reset")


@dataclass(frozen=True)
class AxisMap:
    """One stick axis: evdev code name, raw range, direction, dead zone, full-scale fraction."""

    code: str
    min: int = -32768
    max: int = 32767
    invert: bool = False
    deadzone: float = field(default=0.1, metadata={"lo": 0.0, "hi": 0.89})
    scale: float = field(default=1.0, metadata={"lo": 0.01, "hi": 1.0})


@dataclass(frozen=True)
class Axes:
    """The three commanded quantities."""

    stride: AxisMap
    turn: AxisMap
    spine: AxisMap


@dataclass(frozen=True)
class Buttons:
    """The four buttons (evdev ``BTN_*`` names)."""

    deadman: str
    estop: str
    arm: str
    reset: str


@dataclass(frozen=True)
class GamepadMap:
    """A validated mapping file."""

    axes: Axes
    buttons: Buttons
    source: str = ""

    def axis_codes(self) -> dict[str, int]:
        """Axis role -> evdev code."""
        return {
            role: ABS_CODES[getattr(self.axes, role).code] for role in ("stride", "turn", "spine")
        }

    def button_codes(self) -> dict[str, int]:
        """Button role -> evdev code."""
        return {role: KEY_CODES[getattr(self.buttons, role)] for role in ("deadman", *REQUESTS)}


def load_gamepad_map(path: str | Path | None = None) -> GamepadMap:
    """Read and check a mapping file (default: the shipped one); ConfigError names file and key."""
    p = Path(path) if path is not None else DEFAULT_MAP
    src = str(p)
    data = read_yaml(p)
    data.pop("source", None)
    gm = load_section(data, GamepadMap, src)
    for role in ("stride", "turn", "spine"):
        ax: AxisMap = getattr(gm.axes, role)
        if ax.code not in ABS_CODES:
            raise ConfigError(
                src,
                f"axes.{role}.code",
                f"{ax.code!r} is not an axis; known: {', '.join(ABS_CODES)}",
            )
        if ax.min >= ax.max:
            raise ConfigError(src, f"axes.{role}", f"min ({ax.min}) must be below max ({ax.max})")
    seen: dict[int, str] = {}
    for role in ("deadman", *REQUESTS):
        name = getattr(gm.buttons, role)
        if name not in KEY_CODES:
            raise ConfigError(
                src, f"buttons.{role}", f"{name!r} is not a button; known: {', '.join(KEY_CODES)}"
            )
        code = KEY_CODES[name]
        if code in seen:
            raise ConfigError(
                src,
                f"buttons.{role}",
                f"{name} is already the {seen[code]} button; each role needs its own",
            )
        seen[code] = role
    return GamepadMap(gm.axes, gm.buttons, src)


def normalise(raw: int, lo: int, hi: int, deadzone: float, invert: bool = False) -> float:
    """A raw axis value as [-1, 1] about the centre of [lo, hi], 0 inside the dead zone, the rest
    rescaled so that the output is continuous at its edge."""
    half = (hi - lo) / 2.0
    x = (raw - (lo + hi) / 2.0) / half
    x = min(max(x, -1.0), 1.0)
    if invert:
        x = -x
    if abs(x) <= deadzone:
        return 0.0
    return (abs(x) - deadzone) / (1.0 - deadzone) * (1.0 if x > 0 else -1.0)


class StrideSplit:
    """Left and right strides from a mean ``stride`` and a ``turn`` (half their difference,
    positive turns right), each clipped to [``stride_min``, ``stride_max``] (m)."""

    stride: float
    turn: float
    stride_min: float
    stride_max: float

    @property
    def left(self) -> float:
        """Left stride (m), within the robot's limits."""
        return min(max(self.stride + self.turn, self.stride_min), self.stride_max)

    @property
    def right(self) -> float:
        """Right stride (m), within the robot's limits."""
        return min(max(self.stride - self.turn, self.stride_min), self.stride_max)


class GamepadTeleop(StrideSplit):
    """Events in; the command to send (left, right, spine, stopped) and requests out (pure)."""

    def __init__(
        self, gmap: GamepadMap, stride_min: float, stride_max: float, spine_max: float
    ) -> None:
        self.map = gmap
        self.stride_min, self.stride_max, self.spine_max = stride_min, stride_max, spine_max
        self._axis_role = {code: role for role, code in gmap.axis_codes().items()}
        self._button_role = {code: role for role, code in gmap.button_codes().items()}
        self.ranges = {
            role: (getattr(gmap.axes, role).min, getattr(gmap.axes, role).max)
            for role in self._axis_role.values()
        }
        self.axes = {role: 0.0 for role in ("stride", "turn", "spine")}
        self.deadman = False

    def set_range(self, role: str, lo: int, hi: int) -> None:
        """Use the range the device reports for an axis instead of the file's."""
        self.ranges[role] = (lo, hi)

    def feed(self, events: Iterable[InputEvent]) -> list[str]:
        """Apply events in order; the requests (``estop``/``arm``/``reset``) pressed among them."""
        requests: list[str] = []
        for ev in events:
            if ev.type == EV_ABS and ev.code in self._axis_role:
                role = self._axis_role[ev.code]
                ax: AxisMap = getattr(self.map.axes, role)
                lo, hi = self.ranges[role]
                self.axes[role] = normalise(ev.value, lo, hi, ax.deadzone, ax.invert) * ax.scale
            elif ev.type == EV_KEY and ev.code in self._button_role:
                role = self._button_role[ev.code]
                if role == "deadman":
                    self.deadman = ev.value != 0
                elif ev.value == 1:  # a press; 0 is a release and 2 an auto-repeat
                    requests.append(role)
        return requests

    @property
    def stopped(self) -> bool:
        """True unless the deadman button is held."""
        return not self.deadman

    @property
    def stride(self) -> float:
        """Mean stride (m) from the stride axis (0 when stopped)."""
        if self.stopped:
            return 0.0
        s = self.axes["stride"]
        return s * (self.stride_max if s >= 0 else -self.stride_min)

    @property
    def turn(self) -> float:
        """Half the left-right stride difference (m); positive turns right."""
        return (
            0.0 if self.stopped else self.axes["turn"] * (self.stride_max - self.stride_min) / 2.0
        )

    @property
    def spine(self) -> float:
        """Spine offset (rad), within the limit (0 when stopped)."""
        return 0.0 if self.stopped else self.axes["spine"] * self.spine_max
