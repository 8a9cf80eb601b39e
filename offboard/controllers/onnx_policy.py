"""A learned high-level policy (SAC, SAC-IC) from an ONNX file, run with onnxruntime (no torch).

The file carries its interface as metadata (table in docs/training.md): observation layout and
version, window size and point spacing, integral-compensation settings, action ranges and control
period. At load they are checked against the offboard config, and a mismatch is refused naming the
field and both values, so a policy never runs on an observation it was not trained on.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from offboard.controllers.base import ControlInput, Controller
from offboard.controllers.residual import add_residual, prior_from_metadata
from offboard.observation import OBSERVATION_VERSIONS, ObservationBuilder
from typedconfig import ConfigError
from wire.command import CommandLimits, LocomotionCommand

#: Version of the metadata schema below; bump when a key changes meaning.
POLICY_FORMAT_VERSION = 1

#: Directory of the shipped policies (override with SALAMANDER_POLICIES).
POLICY_DIR = Path(
    os.environ.get("SALAMANDER_POLICIES", Path(__file__).resolve().parents[2] / "policies")
)

SHIPPED = {"sac": "sac.onnx", "sac-ic": "sac-ic.onnx", "sac-ic-paper": "sac-ic-paper.onnx"}

#: Keys compared with the planner config at load (the rest is informative).
CHECKED = (
    "format_version",
    "observation_version",
    "window_n",
    "point_spacing_m",
    "advance_distance_m",
    "position_scale",
    "integral",
    "integral_settings",
    "control_period_s",
    "observation_size",
    "observation_layout",
)


class PolicyMismatchError(ConfigError):
    """The policy file's metadata disagrees with the planner config (names the field, both values)."""


def _integral_settings(obs_cfg: Any) -> dict[str, Any]:
    if not obs_cfg.integral:
        return {}
    common = {
        "ic_scale": obs_cfg.ic_scale,
        "ic_reset_advance": obs_cfg.ic_reset_advance,
        "ic_reset_mode": obs_cfg.ic_reset_mode,
        "ic_decay": obs_cfg.ic_decay,
    }
    if obs_cfg.version == 2:
        return {**common, "ic_bound_x": obs_cfg.ic_bound_x, "ic_bound_y": obs_cfg.ic_bound_y}
    return {**common, "ic_bound_e": obs_cfg.ic_bound_e, "ic_band_m": obs_cfg.ic_band_m}


def interface_metadata(cfg: Any, integral: bool, version: int | None = None) -> dict[str, str]:
    """The checked metadata (strings) a policy for planner config ``cfg`` must carry, with the
    observation ``version`` (default: the config's)."""
    from dataclasses import replace

    hl = cfg.highlevel
    obs_cfg = replace(hl.observation, integral=bool(integral))
    if version is not None:
        obs_cfg = replace(obs_cfg, version=version)
    builder = ObservationBuilder(obs_cfg, hl.window.n)
    layout = [{"name": f.name, "unit": f.unit, "scale": f.scale} for f in builder.layout()]
    ic = _integral_settings(obs_cfg)
    return {
        "format_version": str(POLICY_FORMAT_VERSION),
        "observation_version": str(obs_cfg.version),
        "observation_size": str(builder.size),
        "observation_layout": json.dumps(layout),
        "window_n": str(hl.window.n),
        "point_spacing_m": repr(float(hl.path.spacing)),
        "advance_distance_m": repr(float(hl.window.advance_distance)),
        "position_scale": repr(float(obs_cfg.position_scale)),
        "integral": "true" if integral else "false",
        "integral_settings": json.dumps(ic, sort_keys=True),
        "control_period_s": repr(float(cfg.loop.control_period_s)),
    }


def _same(a: str, b: str) -> bool:
    if a == b:
        return True
    try:
        va, vb = json.loads(a), json.loads(b)
    except ValueError:
        return False
    return _same_value(va, vb)


def _same_value(a: Any, b: Any) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_value(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_value(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, int | float) and isinstance(b, int | float):
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def policy_observation_version(meta: dict[str, str], source: str) -> int:
    """The observation version a policy file declares, refused unless this code builds it."""
    have = meta.get("observation_version")
    if have is None:
        raise PolicyMismatchError(
            source, "observation_version", "missing from the policy metadata; re-export it"
        )
    try:
        version = int(have)
    except ValueError:
        version = None
    if version not in OBSERVATION_VERSIONS:
        raise PolicyMismatchError(
            source,
            "observation_version",
            f"policy was trained on observation version {have}, this planner builds "
            f"{', '.join(map(str, OBSERVATION_VERSIONS))}; retrain or use a matching release",
        )
    return version


def check_metadata(meta: dict[str, str], cfg: Any, limits: CommandLimits, source: str) -> bool:
    """Refuse (PolicyMismatchError) a policy whose metadata does not match ``cfg``; its IC flag.

    The policy's own IC flag and observation version (any of OBSERVATION_VERSIONS) are taken
    as given: the tracker builds that observation for it. Everything else must match ``cfg``.
    """
    if "integral" not in meta:
        raise PolicyMismatchError(
            source, "integral", "no policy metadata in the file; export it with offboard.training"
        )
    integral = meta["integral"] == "true"
    want = interface_metadata(cfg, integral, policy_observation_version(meta, source))
    for key in CHECKED:
        have = meta.get(key)
        if have is None:
            raise PolicyMismatchError(source, key, "missing from the policy metadata; re-export it")
        if not _same(have, want[key]):
            raise PolicyMismatchError(
                source,
                key,
                f"policy was trained with {have} but the planner config gives {want[key]}; "
                "use the config the policy was trained with, or retrain",
            )
    low, high = action_box(meta, source)
    lim_lo = (limits.stride_min, limits.stride_min, -limits.spine_max)
    lim_hi = (limits.stride_max, limits.stride_max, limits.spine_max)
    for i, name in enumerate(("l_left", "l_right", "phi")):
        if low[i] < lim_lo[i] - 1e-12 or high[i] > lim_hi[i] + 1e-12:
            raise PolicyMismatchError(
                source,
                f"action range of {name}",
                f"policy range [{low[i]}, {high[i]}] leaves the command limits "
                f"[{lim_lo[i]}, {lim_hi[i]}]",
            )
    return integral


def action_box(meta: dict[str, str], source: str) -> tuple[list[float], list[float]]:
    """The policy's output range (``action_low``, ``action_high``: 3 finite numbers each, low
    at most high), or PolicyMismatchError naming the key and what is wrong."""
    box = []
    for key in ("action_low", "action_high"):
        text = meta.get(key)
        try:
            values = json.loads(text) if text else None
        except ValueError:
            values = None
        if not (
            isinstance(values, list)
            and len(values) == 3
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
            and all(math.isfinite(v) for v in values)
        ):
            raise PolicyMismatchError(
                source, key, f"must be a JSON list of 3 finite numbers, got {text!r}; re-export it"
            )
        box.append([float(v) for v in values])
    low, high = box
    if any(lo > hi for lo, hi in zip(low, high, strict=True)):
        raise PolicyMismatchError(
            source, "action_low/action_high", f"low {low} exceeds high {high}; re-export it"
        )
    return low, high


def read_metadata(path: str | Path) -> dict[str, str]:
    """The metadata_props of an ONNX file, read with onnxruntime."""
    return dict(_session(path).get_modelmeta().custom_metadata_map)


def _session(path: str | Path):  # -> onnxruntime.InferenceSession
    import onnxruntime as ort

    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(p), "", "policy file not found (train one with `salamander train`)")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    return ort.InferenceSession(str(p), opts, providers=["CPUExecutionProvider"])


def policy_path(name: str) -> Path:
    """The file of a shipped policy name (``sac``, ``sac-ic``, ``sac-ic-paper``) or of an
    ``.onnx`` path."""
    if name in SHIPPED:
        return POLICY_DIR / SHIPPED[name]
    return Path(name)


class OnnxPolicy(Controller):
    """Runs an exported actor: observation (float32) -> (l_left, l_right, phi), inside ``limits``."""

    default_file: str | None = None

    def __init__(
        self, cfg: Any = None, limits: CommandLimits | None = None, path: str | Path | None = None
    ) -> None:
        if cfg is None:
            from offboard.config import load_offboard_config

            cfg = load_offboard_config()
        if not hasattr(cfg, "highlevel") or not hasattr(cfg, "loop"):
            raise TypeError(f"OnnxPolicy needs the OffboardConfig, got {type(cfg).__name__}")
        limits = limits if limits is not None else CommandLimits()
        super().__init__(cfg, limits)
        if path is None:
            if self.default_file is None:
                raise ValueError("OnnxPolicy needs a policy file path")
            path = POLICY_DIR / self.default_file
        self.path = Path(path)
        self._sess = _session(self.path)
        self.metadata = dict(self._sess.get_modelmeta().custom_metadata_map)
        #: whether the policy needs the SAC-IC observation (its metadata says)
        self.integral = check_metadata(self.metadata, cfg, limits, str(self.path))
        self._observation_version = int(self.metadata["observation_version"])
        self._input = self._sess.get_inputs()[0].name
        self._size = int(self.metadata["observation_size"])
        #: a residual policy's prior (its output is a correction of the prior's command)
        self.prior = prior_from_metadata(self.metadata, limits, str(self.path))
        self._box = action_box(self.metadata, str(self.path))

    @property
    def observation_integral(self) -> bool:
        """The observation the policy was trained on: with the integral terms or without."""
        return self.integral

    @property
    def observation_version(self) -> int:
        """The observation version the policy was trained on (the step's tracker builds it)."""
        return self._observation_version

    def reset(self) -> None:
        """Forget the prior's state (a prior with integral action) before a new run."""
        if self.prior is not None:
            self.prior.reset()

    def actions(self, observations: np.ndarray) -> np.ndarray:
        """Batch inference: observations (B, size) -> actions (B, 3) in the policy's ranges (a
        residual policy's: the corrections of its prior's command)."""
        obs = np.ascontiguousarray(observations, dtype=np.float32).reshape(-1, self._size)
        return self._sess.run(None, {self._input: obs})[0]

    def act(self, inp: ControlInput) -> LocomotionCommand:
        """The policy's command for this step's observation, clipped to the command limits."""
        obs = np.asarray(inp.observation, dtype=np.float32)
        if obs.shape != (self._size,):
            raise ValueError(
                f"policy {self.path.name} takes an observation of {self._size} values, got "
                f"{obs.shape}; build it with integral={self.integral}"
            )
        a = self.actions(obs)[0]
        cmd = LocomotionCommand(float(a[0]), float(a[1]), float(a[2]))
        if self.prior is not None:
            cmd = add_residual(self.prior.act(inp), (cmd.left, cmd.right, cmd.spine), *self._box)
        return self.limits.clip(cmd)


class SacPolicy(OnnxPolicy):
    """The shipped SAC policy (policies/sac.onnx)."""

    default_file = SHIPPED["sac"]


class SacIcPolicy(OnnxPolicy):
    """The shipped SAC-IC policy (policies/sac-ic.onnx)."""

    default_file = SHIPPED["sac-ic"]


class SacIcPaperPolicy(OnnxPolicy):
    """SAC-IC in the paper's configuration (policies/sac-ic-paper.onnx): trained on straight
    paths only, observation version 2, the command as its output (no prior)."""

    default_file = SHIPPED["sac-ic-paper"]
