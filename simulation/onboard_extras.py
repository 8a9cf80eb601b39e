"""What a simulated robot adds to the onboard service: its clock in State and its mocap stream.

Real hardware has neither: State's ``sim_time_s`` is null and the trunk pose comes from the lab's
motion capture. `salamander onboard --driver mujoco` passes these to the service it builds.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from simulation.mocap_stream import MocapStream, MocapStreamConfig

if TYPE_CHECKING:
    from hal.drivers.mujoco import MujocoDriver


def simulated_robot_extras(driver: MujocoDriver, stream: MocapStreamConfig) -> dict[str, Any]:
    """OnboardService keyword arguments: ``sim_time`` (the driver's simulated time) and
    ``attachments`` (the trunk pose as a mocap stream, unless ``stream.enabled`` is false)."""
    attachments = [MocapStream(stream, driver.trunk_pose)] if stream.enabled else []
    return {"attachments": attachments, "sim_time": lambda: driver.sim_time}
