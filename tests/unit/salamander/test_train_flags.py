"""`salamander train`'s choice flags offer exactly what the code they configure accepts."""

import argparse
from dataclasses import fields

from offboard.observation import OBSERVATION_VERSIONS
from offboard.training.env import EpisodeConfig
from salamander.commands.train import add_arguments


def _choices(dest: str) -> tuple:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return tuple(next(a for a in parser._actions if a.dest == dest).choices)


def test_the_paths_flag_offers_the_episode_configs_path_choices():
    meta = {f.name: f.metadata for f in fields(EpisodeConfig)}
    assert _choices("paths") == tuple(meta["paths"]["choices"])


def test_the_observation_version_flag_offers_the_versions_the_planner_builds():
    assert _choices("observation_version") == tuple(OBSERVATION_VERSIONS)


def _episode_of(**flags):
    from salamander.commands.train import _episode

    given = {"start_offset": None, "start_yaw": None, "max_steps": None, "paths": None}
    return _episode(argparse.Namespace(**{**given, **flags}))


def test_path_length_sets_the_generated_paths_lengths_with_generated_paths():
    ep = _episode_of(paths="generated", path_length="4,8", max_steps=1200)
    assert ep.generator.length_m == [4.0, 8.0]
    assert ep.path_length_m == EpisodeConfig().path_length_m
    assert ep.max_steps == 1200


def test_path_length_sets_the_straight_lines_lengths_with_straight_paths():
    ep = _episode_of(path_length="2.5,5")
    assert ep.path_length_m == [2.5, 5.0]
    assert ep.generator.length_m == EpisodeConfig().generator.length_m
    assert ep.max_steps == EpisodeConfig().max_steps
