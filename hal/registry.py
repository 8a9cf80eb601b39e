"""Drivers registered by name and imported lazily (the python-can backend pattern)."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from hal.errors import UnknownDriverError

if TYPE_CHECKING:
    from hal.driver import Driver

# name -> "module:Class"; vendor libraries are imported only when a driver is created.
DRIVERS: dict[str, str] = {
    "mujoco": "hal.drivers.mujoco:MujocoDriver",
    "can": "hal.drivers.can:CanDriver",
    "dynamixel": "hal.drivers.dynamixel:DynamixelDriver",
}


def register_driver(name: str, target: str) -> None:
    """Register a driver class by ``"module:Class"`` path under ``name``."""
    DRIVERS[name] = target


def driver_class(name: str) -> type[Driver]:
    """Import and return the driver class registered as ``name``."""
    try:
        target = DRIVERS[name]
    except KeyError:
        known = ", ".join(sorted(DRIVERS))
        raise UnknownDriverError(f"unknown driver {name!r}; known drivers: {known}") from None
    module_name, _, cls_name = target.partition(":")
    module = importlib.import_module(module_name)
    return getattr(module, cls_name)


def create_driver(name: str, **kwargs: Any) -> Driver:
    """Create (but do not open) the driver registered as ``name``."""
    return driver_class(name)(**kwargs)
