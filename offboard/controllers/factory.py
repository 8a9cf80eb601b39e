"""Build a controller by name with its section of the planner config (eval, offboard, results)."""

from __future__ import annotations

from typing import Any

from offboard.controllers import make_controller
from offboard.controllers.base import Controller
from wire.command import CommandLimits


def controller_from_config(name: str, cfg: Any, limits: CommandLimits) -> Controller:
    """``name`` is pi, pure-pursuit, sac, sac-ic or a path to an exported .onnx policy.

    ``cfg`` is the PlannerConfig: classical controllers take their gains section, learned
    policies the whole config (they check their embedded metadata against it).
    """
    if name.endswith(".onnx"):
        from offboard.controllers.onnx_policy import OnnxPolicy

        return OnnxPolicy(cfg, limits, path=name)
    hl = cfg.highlevel
    section = {"pi": hl.pi, "pure-pursuit": hl.pure_pursuit}.get(name, cfg)
    return make_controller(name, section, limits)
