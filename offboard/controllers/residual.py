"""Residual control: a learned, bounded correction added to a classical controller's command.

A residual policy outputs (dl_left, dl_right, dphi) inside a small box; the command is the prior
controller's (pure pursuit) plus that correction, fitted into the command ranges with the stride
difference (the turn) kept where the ranges allow it. Training (:mod:`offboard.training.env`)
and the exported policy (:mod:`offboard.controllers.onnx_policy`) combine the two here, so the
robot runs the arithmetic it was trained with.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from typing import Any

from offboard.controllers.base import Controller, fit_turn
from typedconfig import ConfigError, load_section
from wire.command import CommandLimits, LocomotionCommand

#: No prior: the policy's output is the command itself.
NO_PRIOR = "none"
#: The controllers a residual policy may be trained on top of.
PRIORS = ("pure-pursuit", "pure-pursuit-integral")
#: A correction entry beyond this many widths of its command range acts as that many: the box
#: saturates it alike, and the sums below stay far from an overflow to inf (and inf - inf = NaN).
RESIDUAL_RANGE_WIDTHS = 10.0


def add_residual(
    prior: LocomotionCommand,
    residual: Sequence[float],
    low: Sequence[float],
    high: Sequence[float],
) -> LocomotionCommand:
    """``prior`` plus ``residual`` (dl_left m, dl_right m, dphi rad), inside the command box
    ``low`` .. ``high`` (l_left, l_right, phi); a non-finite residual entry counts as 0."""
    d = []
    for k, v in enumerate(residual):
        x, m = float(v), RESIDUAL_RANGE_WIDTHS * (high[k] - low[k])
        d.append(min(max(x, -m), m) if math.isfinite(x) else 0.0)
    left, right = prior.left + d[0], prior.right + d[1]
    lo, hi = low[0], high[0]
    if not (lo <= left <= hi and lo <= right <= hi):
        left, right = fit_turn(0.5 * (left + right), right - left, lo, hi)
    spine = min(max(prior.spine + d[2], low[2]), high[2])
    return LocomotionCommand(left, right, spine)


def prior_controller(name: str, cfg: Any, limits: CommandLimits) -> Controller:
    """The prior controller ``name`` (one of PRIORS) with its config dataclass ``cfg``."""
    from offboard.controllers import make_controller

    if name not in PRIORS:
        raise ValueError(f"unknown prior controller {name!r}; use one of {', '.join(PRIORS)}")
    return make_controller(name, cfg, limits)


def prior_metadata(name: str, cfg: Any) -> dict[str, str]:
    """The metadata entries that record a residual policy's prior and its settings."""
    return {"prior": name, "prior_config": json.dumps(dataclasses.asdict(cfg), sort_keys=True)}


def prior_from_metadata(
    meta: dict[str, str], limits: CommandLimits, source: str
) -> Controller | None:
    """The prior controller a policy file records (None: the policy has no prior); a ConfigError
    names a prior this code does not have or settings its config class refuses."""
    from offboard.controllers import controller_config_class

    name = meta.get("prior", NO_PRIOR)
    if name == NO_PRIOR:
        return None
    if name not in PRIORS:
        raise ConfigError(
            source,
            "prior",
            f"policy adds its output to {name!r}, which this planner does not have "
            f"(priors: {', '.join(PRIORS)}); use a matching release",
        )
    try:
        settings = json.loads(meta.get("prior_config", ""))
    except ValueError:
        settings = None
    if not isinstance(settings, dict):
        raise ConfigError(source, "prior_config", "missing or not a JSON mapping; re-export it")
    cls = controller_config_class(name)
    # A setting the file does not record takes the value of the release that wrote it.
    settings = {**getattr(cls, "settings_before_they_existed", {}), **settings}
    cfg = load_section(settings, cls, source, "prior_config")
    return prior_controller(name, cfg, limits)
