"""High-level controllers behind one interface, registered by name and imported lazily.

Add a controller with :func:`register_controller` (e.g. ``"sac": "offboard.controllers.onnx:Policy"``);
the class takes ``(cfg, limits)`` and names its config dataclass in ``config_class``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from offboard.controllers.base import ControlInput, Controller
from wire.command import CommandLimits

__all__ = [
    "ControlInput",
    "Controller",
    "UnknownControllerError",
    "controller_class",
    "controller_names",
    "make_controller",
    "register_controller",
]

_REGISTRY: dict[str, str | Callable[..., Controller]] = {
    "pi": "offboard.controllers.pi:PIController",
    "pure-pursuit": "offboard.controllers.pure_pursuit:PurePursuitController",
    "sac": "offboard.controllers.onnx_policy:SacPolicy",
    "sac-ic": "offboard.controllers.onnx_policy:SacIcPolicy",
}


class UnknownControllerError(KeyError):
    """A controller name that is not registered; the message lists the registered names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


def register_controller(name: str, target: str | Callable[..., Controller]) -> None:
    """Register ``target`` ("module:Class" or a class/factory taking (cfg, limits)) as ``name``."""
    _REGISTRY[name] = target


def controller_names() -> tuple[str, ...]:
    """The registered controller names, sorted."""
    return tuple(sorted(_REGISTRY))


def controller_class(name: str) -> Any:
    """The class (or factory) registered as ``name``, imported on first use."""
    try:
        target = _REGISTRY[name]
    except KeyError:
        raise UnknownControllerError(
            f"unknown controller {name!r}; registered: {', '.join(controller_names())}"
        ) from None
    if isinstance(target, str):
        module, _, attr = target.partition(":")
        target = getattr(importlib.import_module(module), attr)
        _REGISTRY[name] = target
    return target


def make_controller(name: str, cfg: Any = None, limits: CommandLimits | None = None) -> Controller:
    """A new controller ``name`` with config ``cfg`` (None: its defaults) and command limits."""
    return controller_class(name)(cfg, limits if limits is not None else CommandLimits())
