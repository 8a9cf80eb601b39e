"""Recorded env transitions: a fixed-seed run of SalamanderPathEnv and the file it was stored in.

``python -m tests.unit.offboard.training.env_recording`` rewrites the recording from the code as it is;
the test compares the code against the stored one, so run it only when a change of the
transitions is intended.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from offboard.simulated_config import load_simulated_config
from offboard.training.env import EpisodeConfig, SalamanderPathEnv
from offboard.training.randomization import SHIPPED
from onboard.locomotion.controller import KERNEL_ENV

RECORDING = Path(__file__).resolve().parent / "data" / "env_transitions.npz"

#: name -> (seed, steps, episode rules, mocap dropout probability, mocap yaw noise (rad))
SCENARIOS = {
    "shipped": (0, 200, EpisodeConfig(max_steps=60), 0.0, 0.0),
    "dropouts": (1, 150, EpisodeConfig(path_length_m=[0.2, 0.3], max_steps=80), 0.1, 0.01),
}
FIELDS = ("obs", "reward", "terminated", "truncated", "cross_track", "path_index", "qpos")


def record(scenario: str) -> dict[str, np.ndarray]:
    """Per env step of ``scenario`` (resets included): the transition and the physics state."""
    seed, steps, episode, dropout, noise_rad = SCENARIOS[scenario]
    base = load_simulated_config()
    cfg = replace(
        base, sim_mocap=replace(base.sim_mocap, dropout_prob=dropout, noise_rad=noise_rad)
    )
    env = SalamanderPathEnv(cfg, integral=True, randomize=SHIPPED, seed=seed, episode=episode)
    rng = np.random.default_rng(seed)
    out: dict[str, list] = {f: [] for f in FIELDS}
    resets = []
    try:
        obs, _ = env.reset(seed=seed)
        resets.append(obs)
        for _ in range(steps):
            a = np.clip(rng.normal((0.8, 0.8, 0.0), 0.3), -1, 1).astype(np.float32)
            obs, rew, term, trunc, info = env.step(a)
            data = env.sim.driver.data
            for name, value in zip(
                FIELDS,
                (
                    obs,
                    rew,
                    term,
                    trunc,
                    info["cross_track_m"],
                    info["path_index"],
                    data.qpos.copy(),
                ),
                strict=True,
            ):
                out[name].append(value)
            if term or trunc:
                obs, _ = env.reset()
                resets.append(obs)
    finally:
        env.close()
    got = {name: np.array(values) for name, values in out.items()}
    got["reset_obs"] = np.array(resets)
    return got


def record_all() -> dict[str, np.ndarray]:
    """Every scenario with each locomotion kernel, keyed ``kernel/scenario/field``."""
    from onboard.locomotion import kernel

    kernels = ["python", *(["compiled"] if kernel.AVAILABLE else [])]
    out = {}
    before = os.environ.get(KERNEL_ENV)
    try:
        for k in kernels:
            os.environ[KERNEL_ENV] = k
            for scenario in SCENARIOS:
                for name, value in record(scenario).items():
                    out[f"{k}/{scenario}/{name}"] = value
    finally:
        if before is None:
            os.environ.pop(KERNEL_ENV, None)
        else:
            os.environ[KERNEL_ENV] = before
    return out


if __name__ == "__main__":
    RECORDING.parent.mkdir(exist_ok=True)
    np.savez_compressed(RECORDING, **record_all())
    print(f"wrote {RECORDING}")
