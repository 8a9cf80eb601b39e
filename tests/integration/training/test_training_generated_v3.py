"""Training on generated paths with observation version 3: the run, the export, the policy on a
validation path (a smoke test, not convergence)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from offboard.controllers.onnx_policy import OnnxPolicy
from offboard.evaluation import run_episode
from offboard.path_generator import PathGeneratorConfig, read_manifest
from offboard.paths import make_path
from offboard.simulated_config import load_simulated_config
from offboard.training.env import EpisodeConfig
from offboard.training.train import TrainOptions, train
from simulation.lockstep import LockstepRobot

VALIDATION = Path(__file__).resolve().parents[3] / "offboard" / "validation"


@pytest.mark.smoke
def test_a_version_3_policy_trained_on_generated_paths_runs_on_a_validation_path(tmp_path):
    base = load_simulated_config()
    hl = base.highlevel
    cfg = replace(base, highlevel=replace(hl, observation=replace(hl.observation, version=3)))
    episode = EpisodeConfig(
        paths="generated",
        generator=PathGeneratorConfig(length_m=[0.6, 1.2], curriculum_episodes=20),
        max_steps=120,
    )
    opts = TrainOptions(
        algo="sac-ic",
        steps=1200,
        learning_starts=200,
        eval_every=0,
        checkpoint_every=10**9,
        out=tmp_path,
        progress=False,
        episode=episode,
        command="smoke",
    )
    res = train(cfg, opts)
    assert res.timesteps == 1200
    # Loaded under the default (version 2) config, it still gets the version 3 observation.
    with LockstepRobot("salamander") as sim:
        policy = OnnxPolicy(base, sim.controller.limits, path=res.policy)
        assert policy.observation_version == 3
        assert policy.metadata["observation_size"] == "11"
        provenance = json.loads(policy.metadata["episode"])
        assert provenance["paths"] == "generated"
        assert provenance["generator"]["curriculum_episodes"] == 20
        row = read_manifest(VALIDATION)[4]
        path = make_path(str(VALIDATION / row["file"]), base.highlevel.path.spacing)
        result = run_episode(sim, path, policy, base, seconds_max=5.0)
    assert len(result.commands) > 20
