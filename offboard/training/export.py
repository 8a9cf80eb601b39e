"""ONNX export of the deterministic SAC actor with its interface metadata embedded.

The graph is ``low + (tanh(mean(obs)) + 1) / 2 * (high - low)``: squashing and rescaling to the
action ranges are inside it, so the output is the command (l_left m, l_right m, phi rad), or for a
residual policy the correction added to its prior's command (``prior`` in the metadata,
:mod:`offboard.controllers.residual`). The batch dimension is dynamic; weights are stored in the
one file.
"""

from __future__ import annotations

import json
import subprocess
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from offboard.controllers.onnx_policy import interface_metadata
from offboard.controllers.residual import NO_PRIOR, prior_metadata
from offboard.training.env import ActionRanges

OPSET = 17


class DeterministicActor(nn.Module):
    """SB3 SAC actor -> tanh(mean) rescaled from [-1, 1] to the action bounds."""

    def __init__(self, actor: nn.Module, low: np.ndarray, high: np.ndarray) -> None:
        super().__init__()
        self.actor = actor
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(high, dtype=torch.float32))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Actions (B, 3) in physical units for observations (B, n_obs)."""
        mean, _log_std, _kw = self.actor.get_action_dist_params(obs)
        return self.low + 0.5 * (torch.tanh(mean) + 1.0) * (self.high - self.low)


def git_commit() -> str:
    """The repository's HEAD commit (with ``-dirty`` if modified), or "unknown"."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("-dirty" if dirty else "")


def policy_metadata(
    cfg: Any, integral: bool, actions: ActionRanges, extra: dict[str, Any] | None = None
) -> dict[str, str]:
    """All metadata_props of a policy file: the checked interface plus provenance; a residual
    policy's prior, its settings and the correction's bounds besides."""
    meta = interface_metadata(cfg, integral)
    if actions.prior != NO_PRIOR:
        meta.update(prior_metadata(actions.prior, cfg.controllers.section(actions.prior)))
        meta["residual_low"] = json.dumps([float(v) for v in actions.policy_low])
        meta["residual_high"] = json.dumps([float(v) for v in actions.policy_high])
    meta.update(
        {
            "policy": "sac-ic" if integral else "sac",
            "action_names": json.dumps(["l_left", "l_right", "phi"]),
            "action_units": json.dumps(["m", "m", "rad"]),
            "action_low": json.dumps([float(v) for v in actions.low]),
            "action_high": json.dumps([float(v) for v in actions.high]),
            "action_output": "scaled: low + (tanh(mean) + 1) / 2 * (high - low), in the graph"
            if actions.prior == NO_PRIOR
            else "residual: residual_low + (tanh(mean) + 1) / 2 * (residual_high - "
            "residual_low), in the graph, added to the prior's command and fitted into "
            "action_low .. action_high",
            "git_commit": git_commit(),
        }
    )
    for k, v in (extra or {}).items():
        meta[k] = v if isinstance(v, str) else json.dumps(v)
    return meta


def export_actor(
    model: Any,
    out: str | Path,
    cfg: Any,
    integral: bool,
    actions: ActionRanges,
    extra: dict[str, Any] | None = None,
    actor: nn.Module | None = None,
) -> Path:
    """Write the deterministic actor of SAC ``model`` (SB3 or sbx; or ``actor``, e.g. an average
    of its weights) to ``out`` (.onnx) with metadata."""
    import onnx

    from offboard.training.backends import torch_actor

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    module = DeterministicActor(
        actor if actor is not None else torch_actor(model), actions.policy_low, actions.policy_high
    ).eval()
    n_obs = int(model.observation_space.shape[0])
    dummy = torch.zeros(1, n_obs, dtype=torch.float32)
    tmp = out.with_suffix(".tmp.onnx")
    # The TorchScript exporter: the dynamo one needs onnxscript (not in the train extra) and trips
    # on SB3's distribution checks (FACTS.md); its deprecation warning is expected.
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            module,
            (dummy,),
            str(tmp),
            input_names=["observation"],
            output_names=["action"],
            dynamic_axes={"observation": {0: "batch"}, "action": {0: "batch"}},
            opset_version=OPSET,
            dynamo=False,
        )
    proto = onnx.load(str(tmp))
    del proto.metadata_props[:]
    for k, v in policy_metadata(cfg, integral, actions, extra).items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.checker.check_model(proto)
    onnx.save(proto, str(out), save_as_external_data=False)
    tmp.unlink(missing_ok=True)
    return out


def update_metadata(path: str | Path, updates: dict[str, str]) -> None:
    """Set metadata_props entries of an exported policy in place (weights untouched)."""
    import onnx

    proto = onnx.load(str(path))
    props = {p.key: p.value for p in proto.metadata_props}
    props.update(updates)
    del proto.metadata_props[:]
    for k, v in props.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.save(proto, str(path), save_as_external_data=False)


def torch_actions(
    model: Any, observations: np.ndarray, actions: ActionRanges, actor: nn.Module | None = None
) -> np.ndarray:
    """Deterministic actions (B, 3) of the torch model (or ``actor``), rescaled as the exported
    graph does (a residual policy's: the corrections)."""
    obs = np.asarray(observations, dtype=np.float32)
    if actor is None:
        a, _ = model.predict(obs, deterministic=True)
    else:
        with torch.no_grad():
            a = actor(torch.as_tensor(obs), deterministic=True).numpy()
    lo, hi = actions.policy_low, actions.policy_high
    return (lo + 0.5 * (np.asarray(a, dtype=np.float64) + 1.0) * (hi - lo)).astype(np.float32)


def record_observations(env: Any, steps: int, seed: int) -> np.ndarray:
    """Observations (steps + 1, n_obs) of ``env`` under random actions, for golden export checks."""
    obs, _ = env.reset(seed=seed)
    recorded = [obs]
    for _ in range(steps):
        obs, _r, terminated, truncated, _i = env.step(env.action_space.sample())
        recorded.append(obs)
        if terminated or truncated:
            obs, _ = env.reset()
    return np.array(recorded, dtype=np.float32)
