from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from sb3_contrib import TQC
from sb3_contrib.common.utils import quantile_huber_loss
from stable_baselines3 import DDPG, SAC, TD3
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import Logger
from torch.nn import functional as F

from wayex.algorithms import (
    FloorOn,
    HostLog,
    TargetMode,
    WayExDDPG,
    WayExSAC,
    WayExTD3,
    WayExTQC,
    WaypointMCReturnReplayBuffer,
    WaypointMCReturnReplayBufferSamples,
    WaypointReplayBuffer,
    WaypointReplayBufferSamples,
    terminated_return_bound,
    waypoint_floor,
    wayex_target,
)
from wayex.reward import WaypointRewardConfig, WaypointRewarder
from wayex.wrappers import WaypointRewardWrapper

ALGORITHMS = [WayExSAC, WayExTD3, WayExDDPG, WayExTQC]
GAMMA = 0.9
TINY: dict[str, Any] = dict(batch_size=32, learning_starts=50, buffer_size=1000, gamma=GAMMA, device="cpu")


def make_env(point_env, point_demo_states) -> WaypointRewardWrapper:
    rewarder = WaypointRewarder(
        demo_features=point_demo_states,
        config=WaypointRewardConfig(gamma=GAMMA, max_episode_steps=20, initial_threshold=0.05, threshold_step_multiplier=0.0),
    )
    return WaypointRewardWrapper(point_env, rewarder)


def make_model(cls, env, **kwargs):
    # a fresh policy_kwargs each time: SB3 writes into the dict it is given
    return cls("MlpPolicy", env, seed=0, **{**TINY, "policy_kwargs": dict(net_arch=[32, 32]), **kwargs})


@pytest.mark.parametrize("mode", [m.value for m in TargetMode])
@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.__name__)
def test_trains_with_every_reading_and_saves_and_loads(cls, mode, point_env, point_demo_states, tmp_path):
    env = make_env(point_env, point_demo_states)
    model = make_model(cls, env, target_mode=mode, waypoint_warmup_steps=50, far_bootstrap=mode != "paper")
    model.learn(200)
    assert model.num_timesteps == 200 and model._n_updates == 150
    model.save(tmp_path / "model.zip")

    loaded = cls.load(tmp_path / "model.zip", env=env, device="cpu")
    assert type(loaded) is cls
    assert loaded.target_mode == mode and loaded.waypoint_warmup_steps == 50 and loaded.far_bootstrap == (mode != "paper")
    assert loaded.replay_buffer_class is WaypointReplayBuffer and isinstance(loaded.replay_buffer, WaypointReplayBuffer)
    obs = np.array([0.3, -0.2], dtype=np.float32)
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    loaded.learn(20, reset_num_timesteps=False)  # the reading, stored as a string, still drives train()
    assert loaded.num_timesteps == 220


def test_ddpg_keeps_ddpg_defaults_through_save_and_load(point_env, point_demo_states, tmp_path):
    env = make_env(point_env, point_demo_states)
    model = make_model(WayExDDPG, env)
    assert (model.policy_delay, model.target_noise_clip, model.critic.n_critics) == (1, 0.0, 1)
    model.save(tmp_path / "ddpg.zip")
    loaded = WayExDDPG.load(tmp_path / "ddpg.zip", device="cpu")
    assert (loaded.policy_delay, loaded.target_noise_clip, loaded.critic.n_critics) == (1, 0.0, 1)
    assert make_model(WayExDDPG, env, policy_kwargs=dict(net_arch=[32, 32], n_critics=2)).critic.n_critics == 2
    with pytest.raises(TypeError, match="policy_delay"):
        make_model(WayExDDPG, env, policy_delay=2)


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
    waypoint_advanced=th.tensor([[0.0], [1.0], [1.0], [0.0]]),
)


def fixed_model(cls, env, monkeypatch, **kwargs):
    """A model whose next train() step sees BATCH, with V' near -3 so that the floors matter."""
    model = make_model(cls, env, **kwargs)
    model.set_logger(Logger(folder=None, output_formats=[]))
    batch = WaypointReplayBufferSamples(**BATCH)
    monkeypatch.setattr(model.replay_buffer, "sample", lambda batch_size, env=None: batch)
    with th.no_grad():
        for net in model.critic_target.q_networks:
            net[-1].bias.fill_(-3.0)
    if cls in (WayExSAC, WayExTQC):
        # a deterministic "sample", so that the test can recompute the soft values
        monkeypatch.setattr(model.actor, "action_log_prob", lambda obs: (th.tanh(obs.flip(1)), -obs.sum(dim=1)))
    targets: list[th.Tensor] = []
    original = model._wayex_critic_target

    def spy(*args: Any, **kw: Any) -> th.Tensor:
        targets.append(original(*args, **kw))
        return targets[-1]

    monkeypatch.setattr(model, "_wayex_critic_target", spy)
    return model, batch, targets


def expected_next_values(model, batch: WaypointReplayBufferSamples) -> th.Tensor:
    """Each algorithm's V'(s') written out from its SB3 definition, with the model's target networks."""
    with th.no_grad():
        s2 = batch.next_observations
        if isinstance(model, WayExTD3):  # and DDPG
            noise = batch.actions.clone().normal_(0, model.target_policy_noise)
            noise = noise.clamp(-model.target_noise_clip, model.target_noise_clip)
            a2 = (model.actor_target(s2) + noise).clamp(-1, 1)
            return th.cat(model.critic_target(s2, a2), dim=1).min(dim=1, keepdim=True).values
        ent_coef = th.exp(model.log_ent_coef.detach())
        a2, log_prob = model.actor.action_log_prob(s2)
        if isinstance(model, WayExTQC):
            n_kept = model.critic.quantiles_total - model.top_quantiles_to_drop_per_net * model.critic.n_critics
            quantiles = th.sort(model.critic_target(s2, a2).reshape(len(s2), -1)).values[:, :n_kept]
            return quantiles - ent_coef * log_prob.reshape(-1, 1)
        q = th.cat(model.critic_target(s2, a2), dim=1).min(dim=1, keepdim=True).values
        return q - ent_coef * log_prob.reshape(-1, 1)


def expected_critic_loss(model, batch: WaypointReplayBufferSamples, target: th.Tensor) -> float:
    with th.no_grad():
        if isinstance(model, WayExTQC):
            return quantile_huber_loss(model.critic(batch.observations, batch.actions), target.unsqueeze(1), sum_over_quantiles=False).item()
        loss = sum(F.mse_loss(q, target) for q in model.critic(batch.observations, batch.actions))
        return (0.5 * loss if isinstance(model, WayExSAC) else loss).item()


def floor_of(mode: str) -> th.Tensor:
    return waypoint_floor(mode, discounts=GAMMA, **{k: BATCH[k] for k in ("rewards", "dones", "waypoint_values", "waypoint_values_prev")})


@pytest.mark.parametrize("far_bootstrap", [True, False])
@pytest.mark.parametrize("mode", [m.value for m in TargetMode])
@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.__name__)
def test_critic_target_is_wayex_target_of_the_algorithms_own_next_values(cls, mode, far_bootstrap, point_env, point_demo_states, monkeypatch):
    env = make_env(point_env, point_demo_states)
    model, batch, targets = fixed_model(cls, env, monkeypatch, target_mode=mode, waypoint_warmup_steps=0, far_bootstrap=far_bootstrap)
    th.manual_seed(123)  # TD3's smoothing noise: the same draw here and in train()
    next_values = expected_next_values(model, batch)
    assert next_values.shape == ((4, 46) if cls is WayExTQC else (4, 1))  # TQC: 2 nets x 25 quantiles, 2 x 2 dropped
    expected = wayex_target(
        mode, discounts=GAMMA, next_values=next_values, warming_up=False, far_bootstrap=far_bootstrap,
        **{k: v for k, v in BATCH.items() if k not in ("observations", "actions", "next_observations", "discounts")},
    )
    assert expected.shape == next_values.shape  # every reading broadcasts the (B, 1) floor against (B, N) quantiles
    loss = expected_critic_loss(model, batch, expected)

    th.manual_seed(123)
    model.train(gradient_steps=1, batch_size=4)
    th.testing.assert_close(targets[0], expected)
    logged = model.logger.name_to_value
    assert logged["train/critic_loss"] == pytest.approx(loss, rel=1e-5)
    if mode == "reward":  # no floor holds targets up in this reading: nothing to log
        assert "wayex/floor_active_fraction" not in logged
    else:
        floor_active = (expected <= floor_of(mode)).float().mean().item()
        assert logged["wayex/floor_active_fraction"] == pytest.approx(floor_active)
    assert logged["wayex/batch_waypoint_value"] == pytest.approx(-3.5)
    assert np.isfinite(logged["train/q_mean"])
    if mode == "bound":
        assert 0.0 < floor_active < 1.0  # the batch exercises both sides of the max


@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.__name__)
def test_floor_on_advance_reaches_every_algorithms_target_and_survives_save_and_load(cls, point_env, point_demo_states, monkeypatch, tmp_path):
    env = make_env(point_env, point_demo_states)
    mode = "bound"
    model, batch, targets = fixed_model(cls, env, monkeypatch, target_mode=mode, waypoint_warmup_steps=0, floor_on="advance")
    th.manual_seed(123)
    next_values = expected_next_values(model, batch)
    columns = {k: v for k, v in BATCH.items() if k not in ("observations", "actions", "next_observations", "discounts")}
    expected = wayex_target(mode, discounts=GAMMA, next_values=next_values, warming_up=False, floor_on="advance", **columns)
    th.manual_seed(123)
    model.train(gradient_steps=1, batch_size=4)
    th.testing.assert_close(targets[0], expected)
    every = wayex_target(mode, discounts=GAMMA, next_values=next_values, warming_up=False, **columns)
    assert not th.allclose(expected[0], every[0])  # row 0 stays in a box it had been in: no floor
    # row 0's bootstrap lies below its floor, but no floor bounds it: not counted as held up
    floor = floor_of(mode)
    held_up = (expected <= floor) & ((BATCH["waypoint_advanced"] > 0) | (expected == floor))
    assert model.logger.name_to_value["wayex/floor_active_fraction"] == pytest.approx(held_up.float().mean().item())
    logged = model.logger.name_to_value["wayex/floor_active_fraction"]
    model.save(tmp_path / "model.zip")
    loaded = cls.load(tmp_path / "model.zip", device="cpu")  # holds the option as the string SB3 saved
    assert FloorOn(loaded.floor_on) is FloorOn.ADVANCE
    log = HostLog()
    with th.no_grad():
        th.testing.assert_close(loaded._wayex_critic_target(batch, next_values, update=0, log=log), expected)
    assert log.means()["wayex/floor_active_fraction"] == pytest.approx(logged)
    for other in ("reward", "paper"):
        with pytest.raises(ValueError, match="floor_on"):
            make_model(cls, env, target_mode=other, floor_on="advance")


@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.__name__)
def test_warm_up_learns_the_floor_alone_for_exactly_the_warm_up_updates(cls, point_env, point_demo_states, monkeypatch):
    env = make_env(point_env, point_demo_states)
    model, _, targets = fixed_model(cls, env, monkeypatch, waypoint_warmup_steps=1)
    model.train(gradient_steps=1, batch_size=4)
    floor = floor_of("bound")
    th.testing.assert_close(targets[0], floor.expand_as(targets[0]))
    assert model.logger.name_to_value["wayex/floor_active_fraction"] == 1.0
    model.train(gradient_steps=1, batch_size=4)
    assert not th.allclose(targets[1], floor.expand_as(targets[1]))


@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.__name__)
def test_options_are_checked(cls, point_env, point_demo_states):
    env = make_env(point_env, point_demo_states)
    with pytest.raises(ValueError, match="needs a WaypointReplayBuffer"):
        make_model(cls, env, replay_buffer_class=ReplayBuffer)
    with pytest.raises(ValueError, match="n-step"):
        make_model(cls, env, n_steps=3)
    with pytest.raises(ValueError, match="waypoint_warmup_steps"):
        make_model(cls, env, waypoint_warmup_steps=-1)
    with pytest.raises(ValueError, match="TargetMode"):
        make_model(cls, env, target_mode="max")
    assert make_model(cls, env, target_mode="reward").replay_buffer_class is WaypointReplayBuffer
    # the far max is the paper's for the floors and off by default for the reward reading, where it drifts
    assert make_model(cls, env, target_mode="reward").far_bootstrap is False
    assert make_model(cls, env, target_mode="bound").far_bootstrap is True
    assert make_model(cls, env, target_mode="reward", far_bootstrap=True).far_bootstrap is True


def test_a_sample_without_waypoint_values_is_refused(point_env, point_demo_states, monkeypatch):
    env = make_env(point_env, point_demo_states)
    model = make_model(WayExTD3, env)
    model.set_logger(Logger(folder=None, output_formats=[]))
    plain = ReplayBuffer(8, env.observation_space, env.action_space, device="cpu")
    monkeypatch.setattr(model, "replay_buffer", plain)
    obs = np.zeros((1, 2), dtype=np.float32)
    plain.add(obs, obs, np.zeros((1, 2)), np.array([-1.0]), np.array([False]), [{}])
    with pytest.raises(TypeError, match="WaypointReplayBuffer samples"):
        model.train(gradient_steps=1, batch_size=1)


class UnreachableFloor(gym.Wrapper):
    """Waypoint values far below any return, so that the bound reading is plain Bellman."""

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info.update(waypoint_value=-1e6, waypoint_value_prev=-1e6, waypoint_proximal=True, waypoint_advanced=True)
        return obs, reward, terminated, truncated, info


@pytest.mark.parametrize("cls, parent", [(WayExSAC, SAC), (WayExTD3, TD3), (WayExDDPG, DDPG), (WayExTQC, TQC)],
                         ids=lambda c: c.__name__)
def test_with_the_floor_out_of_reach_each_algorithm_is_its_sb3_parent(cls, parent, point_env):
    # everything but the target is SB3's: same random draws, same updates, bit for bit
    params = []
    for algorithm, extra in ((parent, {}), (cls, dict(waypoint_warmup_steps=0))):
        env = UnreachableFloor(type(point_env)(seed=0))
        model = algorithm("MlpPolicy", env, seed=0, **{**TINY, "policy_kwargs": dict(net_arch=[32, 32]), **extra})
        model.learn(150)
        params.append([p.detach().clone() for p in model.policy.parameters()])
    for ours, theirs in zip(*params):
        assert th.equal(ours, theirs)


MC_COLUMNS = dict(
    # row 0's episode succeeded, its return above the target; row 1's was truncated (no bound, however
    # high); row 2's has not ended; row 3's succeeded with a return below the target
    mc_returns=th.tensor([[-1.0], [5.0], [5.0], [-50.0]]),
    tail_discounts=th.tensor([[0.0], [0.5], [0.0], [0.0]]),
    tail_observations=th.zeros(4, 2),
    mc_valid=th.tensor([[1.0], [1.0], [0.0], [1.0]]),
)


@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.__name__)
def test_the_mc_bound_lifts_every_algorithms_target_to_a_successful_episodes_return(cls, point_env, point_demo_states, monkeypatch, tmp_path):
    env = make_env(point_env, point_demo_states)
    model, _, targets = fixed_model(cls, env, monkeypatch, waypoint_warmup_steps=0, mc_bound=True)
    assert isinstance(model.replay_buffer, WaypointMCReturnReplayBuffer) and model.replay_buffer.gamma == GAMMA
    batch = WaypointMCReturnReplayBufferSamples(**BATCH, **MC_COLUMNS)
    monkeypatch.setattr(model.replay_buffer, "sample", lambda batch_size, env=None: batch)
    th.manual_seed(123)
    next_values = expected_next_values(model, batch)
    columns = {k: v for k, v in BATCH.items() if k not in ("observations", "actions", "next_observations", "discounts")}
    plain = wayex_target("bound", discounts=GAMMA, next_values=next_values, warming_up=False, **columns)
    plain = plain.expand_as(next_values)
    expected = terminated_return_bound(plain, **{k: MC_COLUMNS[k] for k in ("mc_returns", "tail_discounts", "mc_valid")})
    th.manual_seed(123)
    model.train(gradient_steps=1, batch_size=4)
    th.testing.assert_close(targets[0], expected)
    assert th.all(expected[0] == -1.0) and th.equal(expected[1:], plain[1:])  # only row 0 is lifted
    assert model.logger.name_to_value["wayex/mc_active_fraction"] == pytest.approx(0.25)
    model.save(tmp_path / "model.zip")
    loaded = cls.load(tmp_path / "model.zip", device="cpu")
    assert loaded.mc_bound is True and loaded.replay_buffer_class is WaypointMCReturnReplayBuffer
    with pytest.raises(ValueError, match="mc_bound"):
        make_model(cls, env, target_mode="paper", mc_bound=True)
    with pytest.raises(ValueError, match="needs a WaypointMCReturnReplayBuffer"):
        make_model(cls, env, mc_bound=True, replay_buffer_class=WaypointReplayBuffer)


def test_the_mc_bound_waits_for_the_warm_up(point_env, point_demo_states, monkeypatch):
    env = make_env(point_env, point_demo_states)
    model, _, targets = fixed_model(WayExSAC, env, monkeypatch, waypoint_warmup_steps=1, mc_bound=True)
    batch = WaypointMCReturnReplayBufferSamples(**BATCH, **MC_COLUMNS)
    monkeypatch.setattr(model.replay_buffer, "sample", lambda batch_size, env=None: batch)
    model.train(gradient_steps=1, batch_size=4)
    th.testing.assert_close(targets[0], floor_of("bound"))
    assert "wayex/mc_active_fraction" not in model.logger.name_to_value


def test_a_run_with_the_mc_bound_stores_the_returns_of_its_episodes(point_env, point_demo_states):
    env = make_env(point_env, point_demo_states)
    model = make_model(WayExSAC, env, waypoint_warmup_steps=50, mc_bound=True)
    model.learn(200)
    buffer = model.replay_buffer
    assert buffer.mc_valid[: buffer.pos].mean() > 0.5  # the point env's episodes last at most 20 steps
    assert 0.0 <= model.logger.name_to_value["wayex/mc_active_fraction"] <= 1.0
    # a plain WaypointReplayBuffer sample is refused once the bound is on
    plain = WaypointReplayBuffer(8, env.observation_space, env.action_space, device="cpu")
    obs = np.zeros((1, 2), dtype=np.float32)
    plain.add(obs, obs, np.zeros((1, 2)), np.array([-1.0]), np.array([False]),
              [{"waypoint_value": -1.0, "waypoint_value_prev": -1.0, "waypoint_proximal": True, "waypoint_advanced": False}])
    model.replay_buffer = plain
    with pytest.raises(TypeError, match="needs WaypointMCReturnReplayBuffer samples, got WaypointReplayBufferSamples"):
        model.train(gradient_steps=1, batch_size=1)
