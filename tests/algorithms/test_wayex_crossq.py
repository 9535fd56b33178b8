from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import Logger
from torch.nn import functional as F

from wayex.algorithms import TargetMode, WayExCrossQ, WaypointReplayBuffer, WaypointReplayBufferSamples, waypoint_floor, wayex_target
from wayex.reward import WaypointRewardConfig, WaypointRewarder
from wayex.wrappers import WaypointRewardWrapper

GAMMA = 0.9
TINY: dict[str, Any] = dict(batch_size=32, learning_starts=50, buffer_size=1000, gamma=GAMMA, device="cpu", seed=0)


def make_env(point_env, point_demo_states) -> WaypointRewardWrapper:
    rewarder = WaypointRewarder(
        demo_features=point_demo_states,
        config=WaypointRewardConfig(gamma=GAMMA, max_episode_steps=20, initial_threshold=0.05, threshold_step_multiplier=0.0),
    )
    return WaypointRewardWrapper(point_env, rewarder)


def make_model(env, **kwargs) -> WayExCrossQ:
    # a fresh policy_kwargs each time: SB3 writes into the dict it is given
    return WayExCrossQ("MlpPolicy", env, **{**TINY, "policy_kwargs": dict(net_arch=[32, 32]), **kwargs})


def batch_norm_modes(model: WayExCrossQ) -> list[bool]:
    return [m.training for m in model.policy.modules() if type(m).__name__ == "BatchRenorm1d"]


@pytest.mark.parametrize("mode", [m.value for m in TargetMode])
def test_learns_with_every_reading_and_saves_and_loads(mode, point_env, point_demo_states, tmp_path):
    env = make_env(point_env, point_demo_states)
    model = make_model(env, target_mode=mode, waypoint_warmup_steps=50, far_bootstrap=mode != "paper")
    model.learn(300)
    assert model.num_timesteps == 300 and model._n_updates == 250
    logged = model.logger.name_to_value
    assert np.isfinite(logged["train/critic_loss"]) and np.isfinite(logged["train/q_mean"])
    # net_arch as a list: the critics are as wide as the actor, not CrossQ's 1024
    assert model.critic.qf0[1].out_features == 32 and model.actor.latent_pi[1].out_features == 32
    assert model.policy_delay == 3
    model.save(tmp_path / "model.zip")

    loaded = WayExCrossQ.load(tmp_path / "model.zip", env=env, device="cpu")
    assert type(loaded) is WayExCrossQ
    assert loaded.target_mode == mode and loaded.waypoint_warmup_steps == 50 and loaded.far_bootstrap == (mode != "paper")
    assert loaded.replay_buffer_class is WaypointReplayBuffer and isinstance(loaded.replay_buffer, WaypointReplayBuffer)
    # the batch-norm statistics are part of the policy: the loaded one acts as the saved one
    saved = model.policy.state_dict()
    for key, value in loaded.policy.state_dict().items():
        assert th.equal(value, saved[key]), key
    obs = np.array([0.3, -0.2], dtype=np.float32)
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    loaded.learn(20, reset_num_timesteps=False)  # the reading, stored as a string, still drives train()
    assert loaded.num_timesteps == 320


# rows: near the goal (the floor holds the bound reading up), mid-demo, a success, a far time-out
BATCH = dict(
    observations=th.tensor([[0.1, 0.0], [0.5, 0.0], [0.05, 0.0], [1.5, 1.5]]),
    actions=th.tensor([[-1.0, 0.0], [-0.5, 0.2], [-0.5, 0.0], [0.3, 0.3]]),
    next_observations=th.tensor([[0.0, 0.0], [0.45, 0.02], [0.0, 0.0], [1.53, 1.53]]),
    dones=th.tensor([[0.0], [0.0], [1.0], [0.0]]),
    rewards=th.tensor([[-1.0], [-1.0], [0.0], [-1.0]]),
    discounts=None,
    waypoint_values=th.tensor([[-1.0], [-4.0], [0.0], [-9.0]]),
    waypoint_values_prev=th.tensor([[-1.9], [-4.5], [-1.0], [-9.0]]),
    waypoint_proximal=th.tensor([[1.0], [1.0], [1.0], [0.0]]),
    waypoint_advanced=th.tensor([[1.0], [0.0], [1.0], [0.0]]),
)
WAYPOINT_COLUMNS = ("rewards", "dones", "waypoint_values", "waypoint_values_prev")


def deterministic_actor(obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """A stand-in for the actor's sample, so that the test can recompute the joint pass."""
    return th.tanh(obs.flip(1)), -obs.sum(dim=1)


def fixed_model(env, monkeypatch, **kwargs) -> tuple[WayExCrossQ, WaypointReplayBufferSamples, list[th.Tensor]]:
    """A model whose train() steps see BATCH, with Q near -3 so that the floors matter."""
    model = make_model(env, **kwargs)
    model.set_logger(Logger(folder=None, output_formats=[]))
    batch = WaypointReplayBufferSamples(**BATCH)
    monkeypatch.setattr(model.replay_buffer, "sample", lambda batch_size, env=None: batch)
    with th.no_grad():
        for net in model.critic.q_networks:
            net[-1].bias.fill_(-3.0)
    monkeypatch.setattr(model.actor, "action_log_prob", deterministic_actor)
    targets: list[th.Tensor] = []
    original = model._wayex_critic_target

    def spy(*args: Any, **kw: Any) -> th.Tensor:
        targets.append(original(*args, **kw))
        return targets[-1]

    monkeypatch.setattr(model, "_wayex_critic_target", spy)
    return model, batch, targets


def joint_pass(model: WayExCrossQ, batch: WaypointReplayBufferSamples) -> tuple[th.Tensor, th.Tensor]:
    """CrossQ's joint pass written out on a copy of the critics: (estimates (n_critics, B, 1), V'(s') (B, 1))."""
    critic = copy.deepcopy(model.critic)  # the pass moves the running statistics of the critics it runs on
    critic.set_bn_training_mode(True)
    next_actions, next_log_prob = deterministic_actor(batch.next_observations)
    with th.no_grad():
        q = th.cat(critic(th.cat([batch.observations, batch.next_observations]), th.cat([batch.actions, next_actions])), dim=1)
    current, following = q[:4], q[4:]
    ent_coef = th.exp(model.log_ent_coef.detach())
    return current.T[..., None], following.min(dim=1, keepdim=True).values - ent_coef * next_log_prob.reshape(-1, 1)


def next_values_alone(model: WayExCrossQ, batch: WaypointReplayBufferSamples, *, training: bool) -> th.Tensor:
    """V'(s') from a pass of (a copy of) the critics over (s', a') alone, batch norm in the given mode."""
    critic = copy.deepcopy(model.critic)
    critic.set_bn_training_mode(training)
    next_actions, next_log_prob = deterministic_actor(batch.next_observations)
    with th.no_grad():
        q = th.cat(critic(batch.next_observations, next_actions), dim=1)
    return q.min(dim=1, keepdim=True).values - th.exp(model.log_ent_coef.detach()) * next_log_prob.reshape(-1, 1)


def test_the_floor_on_advance_reaches_the_joint_passs_target(point_env, point_demo_states, monkeypatch):
    env = make_env(point_env, point_demo_states)
    model, batch, targets = fixed_model(env, monkeypatch, target_mode="bound", waypoint_warmup_steps=0, floor_on="advance")
    # the mid-demo row (not an advance) at a waypoint value whose floor lies above the critic's bootstrap
    batch = batch._replace(waypoint_values=th.tensor([[-1.0], [0.0], [0.0], [-9.0]]))
    monkeypatch.setattr(model.replay_buffer, "sample", lambda batch_size, env=None: batch)
    _, next_values = joint_pass(model, batch)
    columns = {k: getattr(batch, k) for k in ("rewards", "dones", "waypoint_values", "waypoint_values_prev",
                                              "waypoint_proximal", "waypoint_advanced")}
    expected = wayex_target("bound", discounts=GAMMA, next_values=next_values, warming_up=False, floor_on="advance", **columns)
    model.train(gradient_steps=1, batch_size=4)
    th.testing.assert_close(targets[0], expected)
    every = wayex_target("bound", discounts=GAMMA, next_values=next_values, warming_up=False, **columns)
    assert expected[1] < every[1] == -1.0  # without the floor, the bootstrap alone
    th.testing.assert_close(expected[[0, 2, 3]], every[[0, 2, 3]])


@pytest.mark.parametrize("far_bootstrap", [True, False])
@pytest.mark.parametrize("mode", [m.value for m in TargetMode])
def test_the_target_is_the_wayex_target_of_the_joint_passs_next_values(mode, far_bootstrap, point_env, point_demo_states, monkeypatch):
    env = make_env(point_env, point_demo_states)
    model, batch, targets = fixed_model(env, monkeypatch, target_mode=mode, waypoint_warmup_steps=0, far_bootstrap=far_bootstrap)
    current, next_values = joint_pass(model, batch)
    # the joint batch statistics are what CrossQ's target rests on: a pass over s' alone, or one
    # with the running statistics (as a target network would make), gives other values
    for training in (True, False):
        assert not th.allclose(next_values_alone(model, batch, training=training), next_values)
    expected = wayex_target(
        mode, discounts=GAMMA, next_values=next_values, warming_up=False, far_bootstrap=far_bootstrap,
        **{k: v for k, v in BATCH.items() if k not in ("observations", "actions", "next_observations", "discounts")},
    )
    loss = 0.5 * sum(F.mse_loss(q, expected) for q in current)

    model.train(gradient_steps=1, batch_size=4)
    th.testing.assert_close(targets[0], expected)
    logged = model.logger.name_to_value
    assert logged["train/critic_loss"] == pytest.approx(float(loss), rel=1e-5)
    assert logged["train/q_mean"] == pytest.approx(float(current[0].mean()), rel=1e-5)
    floor = waypoint_floor(mode, discounts=GAMMA, **{k: BATCH[k] for k in WAYPOINT_COLUMNS})
    if mode == "reward":  # no floor holds targets up in this reading: nothing to log
        assert "wayex/floor_active_fraction" not in logged
    else:
        floor_active = (expected <= floor).float().mean().item()
        assert logged["wayex/floor_active_fraction"] == pytest.approx(floor_active)
        if mode == "bound":
            assert 0.0 < floor_active < 1.0  # the batch exercises both sides of the max
    assert logged["wayex/batch_waypoint_value"] == pytest.approx(-3.5)
    assert "train/actor_loss" not in logged  # the first update of three: the actor waits (policy_delay)
    assert not any(batch_norm_modes(model))


def test_the_warm_up_learns_the_floor_alone_and_the_actor_learns_every_third_update(point_env, point_demo_states, monkeypatch):
    env = make_env(point_env, point_demo_states)
    model, _, targets = fixed_model(env, monkeypatch, waypoint_warmup_steps=1)
    model.train(gradient_steps=1, batch_size=4)
    floor = waypoint_floor("bound", discounts=GAMMA, **{k: BATCH[k] for k in WAYPOINT_COLUMNS})
    th.testing.assert_close(targets[0], floor)
    assert model.logger.name_to_value["wayex/floor_active_fraction"] == 1.0
    model.train(gradient_steps=2, batch_size=4)
    assert not th.allclose(targets[1], floor)
    logged = model.logger.name_to_value
    assert "train/actor_loss" in logged and "train/ent_coef_loss" in logged  # the third update steps the actor


def test_options_are_checked(point_env, point_demo_states):
    env = make_env(point_env, point_demo_states)
    with pytest.raises(ValueError, match="needs a WaypointReplayBuffer"):
        make_model(env, replay_buffer_class=ReplayBuffer)
    with pytest.raises(ValueError, match="n-step"):
        make_model(env, n_steps=3)
    with pytest.raises(ValueError, match="waypoint_warmup_steps"):
        make_model(env, waypoint_warmup_steps=-1)
    assert make_model(env, target_mode="reward").far_bootstrap is False
    # no target networks: the loop's target-network hook has nothing to read from
    with pytest.raises(TypeError, match="no target networks"):
        make_model(env)._next_values(None, None)
