"""Drivers are found by name; an unknown name lists the known ones."""

from __future__ import annotations

import pytest

from hal.errors import HalError, UnknownDriverError
from hal.registry import DRIVERS, create_driver, driver_class


def test_unknown_driver_name_lists_the_known_ones() -> None:
    with pytest.raises(UnknownDriverError) as info:
        driver_class("warp-drive")
    message = str(info.value)
    assert "warp-drive" in message
    for name in ("mujoco", "can", "dynamixel"):
        assert name in message


def test_unknown_driver_is_a_hal_error_and_a_key_error() -> None:
    with pytest.raises(HalError):
        create_driver("nope")
    with pytest.raises(KeyError):
        create_driver("nope")


def test_mujoco_is_registered_and_created_by_name() -> None:
    from hal.drivers.mujoco import MujocoDriver

    assert "mujoco" in DRIVERS
    drv = create_driver("mujoco", period=0.005)
    assert isinstance(drv, MujocoDriver)
    assert drv.name == "mujoco"
    drv.close()


def test_the_bus_drivers_name_the_extra_that_installs_their_libraries() -> None:
    from hal.registry import DRIVERS

    assert DRIVERS.entry("can").extra == "can"
    assert DRIVERS.entry("dynamixel").extra == "serial"
