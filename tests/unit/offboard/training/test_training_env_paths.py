"""Training episodes on generated paths (the path spec option) and on observation version 3."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from offboard.path_generator import FAMILIES, PathGeneratorConfig
from offboard.simulated_config import load_simulated_config
from offboard.training.env import EpisodeConfig, SalamanderPathEnv
from typedconfig import ConfigError
from typedconfig.loading import load_section

GENERATED = EpisodeConfig(paths="generated", max_steps=5)


def episode_paths(episode: EpisodeConfig, seed: int, n: int, cfg=None) -> list:
    env = SalamanderPathEnv(cfg or load_simulated_config(), seed=seed, episode=episode)
    try:
        out = []
        for _ in range(n):
            env.reset()
            out.append(env.loop.path)
        return out
    finally:
        env.close()


def test_straight_paths_are_the_default_episode_spec():
    assert EpisodeConfig().paths == "straight"
    assert {p.name for p in episode_paths(EpisodeConfig(max_steps=5), 0, 3)} == {"straight"}


def test_generated_episodes_draw_the_generator_families():
    names = {p.name for p in episode_paths(GENERATED, 0, 12)}
    assert names <= set(FAMILIES)
    assert len(names) >= 3


def test_generated_episodes_are_the_same_for_the_same_env_seed():
    a = episode_paths(GENERATED, 4, 3)
    b = episode_paths(GENERATED, 4, 3)
    for pa, pb in zip(a, b, strict=True):
        np.testing.assert_array_equal(pa.points, pb.points)


def test_the_curriculum_starts_each_env_on_gentle_curves():
    gen = PathGeneratorConfig(
        families=["arc"], weights=[1.0], curriculum_episodes=1000, curriculum_start_radius_m=2.0
    )
    (path,) = episode_paths(replace(GENERATED, generator=gen), 1, 1)
    heading = np.unwrap(np.arctan2(*np.diff(path.points, axis=0).T[::-1]))
    assert abs(heading[-1] - heading[0]) / (path.length - path.spacing) <= 0.5 + 0.05


def test_the_path_spec_is_checked_when_the_episode_config_is_loaded():
    with pytest.raises(ConfigError, match="paths"):
        load_section({"paths": "zigzag"}, EpisodeConfig, "train.yaml")
    loaded = load_section(
        {"paths": "generated", "generator": {"curriculum_episodes": 200}}, EpisodeConfig, "t.yaml"
    )
    assert loaded.generator.curriculum_episodes == 200


def test_an_env_on_observation_version_3_steps_with_its_11_entries():
    cfg = load_simulated_config()
    hl = cfg.highlevel
    cfg = replace(cfg, highlevel=replace(hl, observation=replace(hl.observation, version=3)))
    env = SalamanderPathEnv(cfg, integral=True, seed=0, episode=GENERATED)
    try:
        obs, _ = env.reset()
        assert env.observation_space.shape == (11,) == obs.shape
        obs, *_ = env.step(np.zeros(3, np.float32))
        assert obs.shape == (11,) and np.all(np.isfinite(obs))
    finally:
        env.close()


def test_mirrored_replay_negates_the_version_3_lateral_integral():
    from offboard.training.buffer import mirror_indices

    assert mirror_indices(5, integral=True, version=3) == [1, 3, 5, 7, 9, 10]
    assert mirror_indices(5, integral=True) == [1, 3, 5, 7, 9, 11]
