"""Drivers registered by name and imported lazily (the python-can backend pattern)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from hal.errors import UnknownDriverError
from typedconfig.registry import Entry, Registry

if TYPE_CHECKING:
    from hal.driver import Driver

# Vendor libraries are imported only when a driver is created; the extra installs them.
DRIVERS: Registry[type[Driver]] = Registry(
    "driver",
    {
        "mujoco": Entry("hal.drivers.mujoco:MujocoDriver"),
        "can": Entry("hal.drivers.can:CanDriver", extra="can"),
        "dynamixel": Entry("hal.drivers.dynamixel:DynamixelDriver", extra="serial"),
    },
    error=UnknownDriverError,
)


def register_driver(name: str, target: str, extra: str | None = None) -> None:
    """Register a driver class by ``"module:Class"`` path under ``name``."""
    DRIVERS.register(name, target, extra=extra)


def driver_names() -> tuple[str, ...]:
    """The registered driver names, sorted."""
    return DRIVERS.names()


def driver_class(name: str) -> type[Driver]:
    """Import and return the driver class registered as ``name``."""
    return DRIVERS.get(name)


def create_driver(name: str, **kwargs: Any) -> Driver:
    """Create (but do not open) the driver registered as ``name``."""
    return driver_class(name)(**kwargs)
