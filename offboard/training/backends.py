"""SAC implementations behind one choice: Stable-Baselines3 on torch, or sbx on JAX.

Both train the same algorithm with the same hyperparameters, replay buffer and env; sbx runs the
gradient steps compiled by XLA, several times faster on these tiny nets. Whatever the backend,
the live actor is handed on as an SB3 torch actor (:func:`torch_actor`; for sbx a mirror with
the same layout whose weights are copied from the JAX parameters), so actor averaging, the ONNX
export and its golden check do not depend on the backend: the exported file is the same graph.
"""

from __future__ import annotations

import os
import weakref
from typing import Any

import numpy as np

BACKENDS = ("sb3", "sbx")

_mirrors: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def default_backend() -> str:
    """The backend used when none is chosen: sbx when its package is installed (its updates
    are several times faster, docs/training.md), else sb3."""
    import importlib.util

    return "sbx" if importlib.util.find_spec("sbx") is not None else "sb3"


def check_backend(name: str) -> str:
    """``name`` if it is a known backend whose package is installed; an error naming the fix."""
    if name not in BACKENDS:
        raise ValueError(f"unknown SAC backend {name!r}; use one of {', '.join(BACKENDS)}")
    if name == "sbx":
        import importlib.util

        if importlib.util.find_spec("sbx") is None:
            raise ValueError(
                "SAC backend 'sbx' needs the sbx-rl package: pip install 'salamander-stack[sbx]' "
                "(or use --backend sb3)"
            )
    return name


def sac_class(backend: str) -> type:
    """The SAC class of ``backend``."""
    if check_backend(backend) == "sbx":
        # One XLA thread: the nets are tiny and the other core runs the envs (set before jax).
        os.environ.setdefault(
            "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
        )
        from sbx import SAC
    else:
        from stable_baselines3 import SAC
    return SAC


def policy_kwargs(backend: str, net_arch: list[int]) -> dict[str, Any]:
    """Network layout for ``backend``: ``net_arch`` hidden ReLU layers for actor and critics."""
    if check_backend(backend) == "sbx":
        import flax.linen

        return {"net_arch": list(net_arch), "activation_fn": flax.linen.relu}
    import torch

    return {"net_arch": list(net_arch), "activation_fn": torch.nn.ReLU}


def device_kwargs(backend: str) -> dict[str, Any]:
    """Constructor/load arguments choosing the CPU (sbx has no ``device``: JAX picks it)."""
    return {} if check_backend(backend) == "sbx" else {"device": "cpu"}


def is_sbx(model: Any) -> bool:
    """Whether ``model`` is an sbx (JAX) model."""
    return type(model).__module__.startswith("sbx.")


def torch_actor(model: Any):  # -> torch.nn.Module
    """The live actor of SAC ``model`` as an SB3 torch actor (``get_action_dist_params``)."""
    if not is_sbx(model):
        return model.policy.actor
    mirror = _mirrors.get(model)
    if mirror is None:
        mirror = _mirror_actor(model)
        _mirrors[model] = mirror
    copy_jax_actor(model.policy.actor_state.params, mirror)
    return mirror


def _mirror_actor(model: Any):  # -> torch.nn.Module
    import torch
    from stable_baselines3.common.torch_layers import FlattenExtractor
    from stable_baselines3.sac.policies import Actor

    obs, act = model.observation_space, model.action_space
    extractor = FlattenExtractor(obs)
    actor = Actor(
        obs,
        act,
        list(model.policy.net_arch_pi),
        extractor,
        extractor.features_dim,
        activation_fn=torch.nn.ReLU,
    )
    return actor.eval()


def copy_jax_actor(params: Any, actor: Any) -> None:
    """Copy sbx's actor parameters (Dense_0 .. Dense_k hidden, then mean, then log std) into the
    SB3 torch ``actor`` of the same layout (latent_pi linears, mu, log_std)."""
    import torch

    p = params["params"]
    dense = [p[f"Dense_{i}"] for i in range(len(p))]
    linears = _linears(actor)
    if len(dense) != len(linears):
        raise ValueError(
            f"sbx actor has {len(dense)} dense layers, the torch mirror {len(linears)}; "
            "the two layouts differ"
        )
    with torch.no_grad():
        for lin, d in zip(linears, dense, strict=True):
            kernel = np.asarray(d["kernel"], dtype=np.float32)
            lin.weight.copy_(torch.from_numpy(kernel.T.copy()))
            lin.bias.copy_(torch.from_numpy(np.array(d["bias"], dtype=np.float32)))


def _linears(actor: Any) -> list:
    import torch

    return [m for m in actor.latent_pi if isinstance(m, torch.nn.Linear)] + [
        actor.mu,
        actor.log_std,
    ]


def jax_params_from_torch(actor: Any, like: Any) -> Any:
    """sbx actor parameters (the structure of ``like``) holding the torch ``actor``'s weights."""
    import jax.numpy as jnp

    p = dict(like["params"])
    for i, lin in enumerate(_linears(actor)):
        p[f"Dense_{i}"] = {
            "kernel": jnp.asarray(lin.weight.detach().numpy().T),
            "bias": jnp.asarray(lin.bias.detach().numpy()),
        }
    return {**like, "params": p}
