"""CI smoke test of training (not convergence): train briefly, export, run the policy in a loop.

Convergence is shown by the committed training logs under policies/, not here.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from offboard.controllers.onnx_policy import OnnxPolicy
from offboard.evaluation import run_episode
from offboard.paths import make_path
from offboard.simulated_config import load_simulated_config
from offboard.training.env import ActionRanges, EpisodeConfig, SalamanderPathEnv
from offboard.training.train import TrainOptions, train
from simulation.lockstep import LockstepRobot
from typedconfig import ConfigError
from wire.command import LocomotionCommand

SMOKE_STEPS = 2000  # "a few thousand": 1800 SAC updates after learning_starts (200)


@pytest.mark.smoke
@pytest.mark.slow
def test_smoke_train_export_load_and_run_one_episode(tmp_path):
    cfg = load_simulated_config()
    opts = TrainOptions(
        algo="sac-ic",
        backend="sb3",  # the golden check below loads the checkpoint with SB3
        steps=SMOKE_STEPS,
        learning_starts=200,
        eval_every=0,
        checkpoint_every=10**9,
        out=tmp_path,
        progress=False,
        episode=EpisodeConfig(path_length_m=[0.5, 1.0]),
        command="smoke",
    )
    res = train(cfg, opts)
    assert res.timesteps == SMOKE_STEPS
    assert (tmp_path / "learning_curve.csv").read_text().count("\n") >= 2
    assert (tmp_path / "learning_curve.png").stat().st_size > 0
    assert json.loads((tmp_path / "state.json").read_text())["timesteps"] == SMOKE_STEPS

    with LockstepRobot("salamander") as sim:
        ctrl = OnnxPolicy(cfg, sim.controller.limits, path=res.policy)
        path = make_path("straight", cfg.highlevel.path.spacing, cfg.highlevel.path)
        result = run_episode(sim, path, ctrl, cfg, seconds_max=10.0)
    assert result.metrics.duration_s > 0.0
    assert len(result.commands) > 50
    limits = sim.controller.limits
    assert all(limits.contains(LocomotionCommand(*c)) for c in result.commands)

    # Golden check on the trained model: the exported actor is the averaged one, so its torch
    # weights come from the checkpoint's actor_average.pt.
    from stable_baselines3 import SAC

    from offboard.training.averaging import ActorAverage
    from offboard.training.export import record_observations, torch_actions

    model = SAC.load(tmp_path / "checkpoint.zip", device="cpu")
    average = ActorAverage(model.policy.actor, opts.actor_average_tau)
    average.load(tmp_path / "actor_average.pt")
    env = SalamanderPathEnv(cfg, integral=True, seed=7, episode=opts.episode)
    try:
        observations = record_observations(env, 40, seed=7)
    finally:
        env.close()
    expected = torch_actions(model, observations, ActionRanges(), actor=average.actor)
    np.testing.assert_allclose(ctrl.actions(observations), expected, atol=1e-5)
    live = torch_actions(model, observations, ActionRanges())
    assert not np.allclose(live, expected, atol=1e-5)  # what was exported is the average


def tiny_run(out, **options) -> dict:
    """TrainOptions fields of a run of a few hundred steps on short paths, without evaluation."""
    return dict(
        learning_starts=100,
        eval_every=0,
        checkpoint_every=10**9,
        out=out,
        progress=False,
        episode=EpisodeConfig(path_length_m=[0.5, 0.8]),
        **options,
    )


@pytest.mark.smoke
@pytest.mark.slow
def test_smoke_training_resumes_from_its_checkpoint(tmp_path):
    cfg = load_simulated_config()
    base = tiny_run(tmp_path, algo="sac")
    train(cfg, TrainOptions(steps=300, envs=1, **base))
    res = train(cfg, TrainOptions(steps=200, resume=True, envs=1, **base))
    assert res.timesteps == 500
    with pytest.raises(ConfigError, match="stored its replay buffer with --envs 1; resume it"):
        train(cfg, TrainOptions(steps=200, resume=True, envs=2, **base))
    assert len(json.loads((tmp_path / "state.json").read_text())["runs"]) == 2
    assert (tmp_path / "actor_average.pt").exists()  # the exported average survives a resume


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--start-yaw", "5"], "--start-yaw must be in"),
        (["--start-offset", "-1"], "--start-offset must be in"),
        (["--eval-paths", "straight,sine"], "unknown scenario sine"),
        (["--paths", "zigzag"], "argument --paths: invalid choice: 'zigzag'"),
        (["--observation-version", "4"], "argument --observation-version: invalid choice: 4"),
        (["--actor-average", "2"], "--actor-average must be in"),
        (["--steps", "0"], "--steps must be >= 1"),
        (["--env-threads", "0"], "--env-threads must be >= 1"),
        (["--env-workers", "0"], "--env-workers must be >= 1"),
        (["--env-workers", "2", "--env-processes"], "not allowed with argument"),
        (["--prior", "stanley"], "argument --prior: invalid choice: 'stanley'"),
        (["--path-length", "3,2"], "--path-length must be LO,HI with 0.2 <= LO <= HI <= 100 m"),
        (["--path-length", "4"], "--path-length must be LO,HI in metres, got '4'"),
        (["--max-steps", "0"], "--max-steps must be in [1, 100000]"),
    ],
)
def test_train_cli_refuses_a_bad_flag_with_exit_2_naming_it(tmp_path, flags, message):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "salamander",
            "train",
            "--algo",
            "sac",
            "--out",
            str(tmp_path),
            *flags,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out.stderr
    assert message in out.stderr
    assert not any(tmp_path.iterdir())  # nothing started


@pytest.mark.smoke
@pytest.mark.slow
def test_the_sbx_backend_trains_exports_resumes_and_refuses_the_other_backend(tmp_path):
    cfg = load_simulated_config()
    base = tiny_run(tmp_path, algo="sac-ic", envs=1, backend="sbx")
    train(cfg, TrainOptions(steps=300, **base))
    res = train(cfg, TrainOptions(steps=200, resume=True, **base))
    assert res.timesteps == 500
    policy = OnnxPolicy(cfg, LockstepRobot("salamander").controller.limits, path=res.policy)
    size = int(policy.metadata["observation_size"])
    assert policy.actions(np.zeros((1, size), np.float32)).shape == (1, 3)
    with pytest.raises(
        ConfigError, match="trained with --backend sbx; resume it with --backend sbx"
    ):
        train(cfg, TrainOptions(steps=100, resume=True, **{**base, "backend": "sb3"}))


@pytest.mark.smoke
@pytest.mark.slow
def test_a_residual_run_exports_its_prior_and_refuses_a_resume_without_it(tmp_path):
    cfg = load_simulated_config()
    limits = LockstepRobot("salamander").controller.limits
    actions = ActionRanges.for_prior("pure-pursuit", limits)
    base = tiny_run(tmp_path, algo="sac-ic", envs=1)
    res = train(cfg, TrainOptions(steps=300, actions=actions, **base))
    policy = OnnxPolicy(cfg, limits, path=res.policy)
    assert policy.metadata["prior"] == "pure-pursuit" and policy.prior is not None
    with pytest.raises(ConfigError, match="trained with --prior pure-pursuit; resume it"):
        train(cfg, TrainOptions(steps=100, resume=True, **base))
