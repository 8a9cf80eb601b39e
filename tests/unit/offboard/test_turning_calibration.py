"""Pure pursuit turns by the robot's turning calibration: the loader fills the gain the file leaves unset."""

import dataclasses
from pathlib import Path

import pytest
import yaml

from hal.calibration import TurningModel, read_calibration
from offboard.config import load_offboard_config, stride_per_curvature, with_calibration
from offboard.controllers.pure_pursuit import (
    DIFFERENTIAL_DRIVE_STRIDE_PER_CURVATURE,
    PurePursuitController,
)
from typedconfig import ConfigError
from wire.command import CommandLimits

SHIPPED = Path(__file__).resolve().parents[3] / "calibration" / "robots" / "salamander.yaml"
PURSUITS = ("pure-pursuit", "pure-pursuit-integral")


def _planner(tmp_path: Path, calibration: Path | None, controllers: dict | None = None) -> Path:
    body: dict = {"controllers": controllers or {}}
    if calibration is not None:
        body["calibration"] = str(calibration)
    p = tmp_path / "planner.yaml"
    p.write_text(yaml.safe_dump(body))
    return p


def _calibration(tmp_path: Path, per_stride_difference: float | None) -> Path:
    data = yaml.safe_load(SHIPPED.read_text())
    if per_stride_difference is None:
        del data["turning"]
    else:
        data["turning"]["model"]["per_stride_difference"] = per_stride_difference
    p = tmp_path / "salamander.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def test_the_stride_difference_per_curvature_inverts_the_fitted_turning_model():
    # curvature = c1 (left - right): a stride difference right - left of 1/|c1| turns at 1/m.
    assert stride_per_curvature(TurningModel(per_stride_difference=-20.0), "f") == 0.05


def test_the_shipped_config_turns_pure_pursuit_by_the_shipped_calibration():
    model = read_calibration("salamander").turning.model
    cfg = load_offboard_config()
    for name in PURSUITS:
        assert cfg.controllers.section(name).stride_per_curvature == pytest.approx(
            -1.0 / model.per_stride_difference
        )


def test_a_gain_the_planner_file_gives_is_kept(tmp_path):
    p = _planner(tmp_path, None, {"pure-pursuit": {"stride_per_curvature": 0.03}})
    cfg = load_offboard_config(p)
    assert cfg.controllers.section("pure-pursuit").stride_per_curvature == 0.03
    assert cfg.controllers.section("pure-pursuit-integral").stride_per_curvature != 0.03


def test_the_calibration_file_the_planner_names_is_the_one_read(tmp_path):
    p = _planner(tmp_path, _calibration(tmp_path, -25.0))
    assert load_offboard_config(p).controllers.section("pure-pursuit").stride_per_curvature == 0.04


def test_without_a_turning_calibration_pure_pursuit_uses_the_differential_drive_model(tmp_path):
    cfg = load_offboard_config(_planner(tmp_path, _calibration(tmp_path, None)))
    section = cfg.controllers.section("pure-pursuit")
    assert section.stride_per_curvature is None
    controller = PurePursuitController(section, CommandLimits())
    assert controller.stride_per_curvature == DIFFERENTIAL_DRIVE_STRIDE_PER_CURVATURE


def test_loading_without_a_robot_applies_no_calibration():
    cfg = load_offboard_config(robot_id=None)
    assert cfg.controllers.section("pure-pursuit").stride_per_curvature is None


@pytest.mark.parametrize("c1", [0.0, 5.0, -0.5])
def test_a_turning_model_that_cannot_steer_is_refused_naming_the_file_and_key(tmp_path, c1):
    cal = _calibration(tmp_path, c1)
    with pytest.raises(
        ConfigError, match=r"turning\.model\.per_stride_difference.*calibrate turning"
    ) as err:
        load_offboard_config(_planner(tmp_path, cal))
    assert str(cal) in str(err.value)


def test_the_offboard_commands_calibration_file_steers_pure_pursuit(tmp_path):
    # `salamander offboard --calibration FILE` loads without a robot, then applies FILE.
    cfg = load_offboard_config(robot_id=None)
    cfg = dataclasses.replace(cfg, calibration=str(_calibration(tmp_path, -40.0)))
    cfg = with_calibration(cfg, "salamander")
    assert cfg.controllers.section("pure-pursuit-integral").stride_per_curvature == 0.025
