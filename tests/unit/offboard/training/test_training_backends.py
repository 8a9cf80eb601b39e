"""SAC backends: an sbx (JAX) model exports the same ONNX graph, whose actions are JAX's own."""

from __future__ import annotations

import numpy as np
import onnx
import pytest

from offboard.controllers.onnx_policy import OnnxPolicy
from offboard.simulated_config import load_simulated_config
from offboard.training.backends import check_backend, policy_kwargs, torch_actor
from offboard.training.env import ActionRanges, EpisodeConfig, SalamanderPathEnv
from offboard.training.export import export_actor, record_observations, torch_actions
from wire.command import CommandLimits

ACTIONS = ActionRanges()


def fresh_model(backend: str, env: SalamanderPathEnv):
    from offboard.training.backends import device_kwargs, sac_class

    return sac_class(backend)(
        "MlpPolicy",
        env,
        buffer_size=100,
        seed=0,
        policy_kwargs=policy_kwargs(backend, [32, 32, 32]),
        **device_kwargs(backend),
    )


def perturbed(state, seed: int):
    import jax

    rng = np.random.default_rng(seed)
    params = jax.tree_util.tree_map(
        lambda w: w + rng.normal(0.0, 0.05, w.shape).astype(np.float32), state.params
    )
    return state.replace(params=params)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A fresh Table I sbx model, its exported ONNX, an SB3 model's export and recorded obs."""
    cfg = load_simulated_config()
    env = SalamanderPathEnv(
        cfg, integral=True, seed=1, episode=EpisodeConfig(path_length_m=[0.5, 0.5], max_steps=30)
    )
    try:
        models = {b: fresh_model(b, env) for b in ("sb3", "sbx")}
        # Non-zero biases, as after training: flax starts them at zero, and the exporter folds
        # equal initializers into one (Identity nodes), which would hide a real difference.
        models["sbx"].policy.actor_state = perturbed(models["sbx"].policy.actor_state, seed=2)
        recorded = record_observations(env, 25, seed=4)
    finally:
        env.close()
    out = tmp_path_factory.mktemp("policy")
    paths = {
        b: export_actor(m, out / f"{b}.onnx", cfg, True, ACTIONS, {"training_command": "test"})
        for b, m in models.items()
    }
    return cfg, models, paths, recorded


def test_the_sbx_export_gives_the_jax_actors_own_actions_to_1e5(exported):
    cfg, models, paths, observations = exported
    ctrl = OnnxPolicy(cfg, CommandLimits(), path=paths["sbx"])
    rng = np.random.default_rng(0)  # plus observations that saturate the tanh
    obs = np.vstack((observations, rng.normal(0, 3, (20, observations.shape[1])))).astype(
        np.float32
    )
    # torch_actions without an actor asks the model itself: here JAX's deterministic policy.
    np.testing.assert_allclose(
        ctrl.actions(obs), torch_actions(models["sbx"], obs, ACTIONS), atol=1e-5
    )


def test_both_backends_export_the_same_graph_and_metadata(exported):
    _cfg, _models, paths, _obs = exported
    sb3, sbx = (onnx.load(str(paths[b])) for b in ("sb3", "sbx"))
    assert [n.op_type for n in sb3.graph.node] == [n.op_type for n in sbx.graph.node]
    assert [tuple(i.dims) for i in sb3.graph.initializer] == [
        tuple(i.dims) for i in sbx.graph.initializer
    ]
    assert {p.key: p.value for p in sb3.metadata_props}.keys() == {
        p.key: p.value for p in sbx.metadata_props
    }.keys()


def test_the_torch_mirror_follows_the_jax_weights_after_they_change(exported):
    _cfg, models, _paths, observations = exported
    model = models["sbx"]
    state = model.policy.actor_state
    torch_actor(model)  # the mirror exists and holds the current weights
    model.policy.actor_state = perturbed(state, seed=3)
    try:
        obs = observations.astype(np.float32)
        got = torch_actions(model, obs, ACTIONS, actor=torch_actor(model))
        np.testing.assert_allclose(got, torch_actions(model, obs, ACTIONS), atol=1e-5)
    finally:
        model.policy.actor_state = state


def test_an_unknown_backend_is_refused_naming_the_choices():
    with pytest.raises(ValueError, match="unknown SAC backend 'tf'; use one of sb3, sbx"):
        check_backend("tf")


def test_the_jax_average_equals_the_torch_average_of_the_same_weights(exported, tmp_path):
    from offboard.training.averaging import ActorAverage, JaxActorAverage

    _cfg, models, _paths, observations = exported
    model = models["sbx"]
    state = model.policy.actor_state
    jax_avg = JaxActorAverage(model, tau=0.2)
    torch_avg = ActorAverage(torch_actor(model), tau=0.2)
    try:
        for seed, n in ((4, 1), (5, 3)):
            model.policy.actor_state = perturbed(state, seed)
            jax_avg.follow(model, n)
            torch_avg.follow(model, n)
        obs = observations.astype(np.float32)
        want = torch_actions(model, obs, ACTIONS, actor=torch_avg.actor)
        np.testing.assert_allclose(
            torch_actions(model, obs, ACTIONS, actor=jax_avg.actor), want, atol=1e-6
        )
        jax_avg.save(tmp_path / "avg.pt")
        again = JaxActorAverage(model, tau=0.2)
        again.load(tmp_path / "avg.pt")
        model.policy.actor_state = perturbed(state, 6)  # the loaded average goes on averaging
        again.follow(model, 2)
        torch_avg.follow(model, 2)
        np.testing.assert_allclose(
            torch_actions(model, obs, ACTIONS, actor=again.actor),
            torch_actions(model, obs, ACTIONS, actor=torch_avg.actor),
            atol=1e-6,
        )
    finally:
        model.policy.actor_state = state
