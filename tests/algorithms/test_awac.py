from __future__ import annotations

import math

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer

from wayex.algorithms.awac import AWAC, awac_weights
from wayex.algorithms.mcac import MCReturnReplayBuffer

DEMO_ACTION = np.array([-0.6, 0.3], dtype=np.float32)


def small_awac(env, **kw) -> AWAC:
    return AWAC("MlpPolicy", env, batch_size=32, learning_starts=50, buffer_size=1000,
                policy_kwargs={"net_arch": [32, 32]}, seed=0, device="cpu", **kw)


def add_demo(model: AWAC, env) -> np.ndarray:
    """Roll the env out with one constant action and put the transitions in the buffer as the demo helper will."""
    obs, _ = env.reset(seed=0)
    states = [obs]
    for _ in range(20):
        next_obs, reward, terminated, truncated, _ = env.step(DEMO_ACTION)
        done = terminated or truncated
        model.replay_buffer.add(obs[None], next_obs[None], DEMO_ACTION[None], np.array([reward]), np.array([done]),
                                [{"TimeLimit.truncated": truncated and not terminated}])
        obs = next_obs
        states.append(obs)
        if done:
            break
    return np.asarray(states[:-1])


def demo_log_prob(model: AWAC, states: np.ndarray) -> float:
    with th.no_grad():
        mean, log_std, kwargs = model.actor.get_action_dist_params(th.as_tensor(states))
        dist = model.actor.action_dist.proba_distribution(mean, log_std, **kwargs)
        return dist.log_prob(th.as_tensor(DEMO_ACTION).expand(len(states), -1)).mean().item()


def test_weights_are_the_batch_softmax_of_the_advantages_times_the_batch_size():
    advantages = th.tensor([[0.0], [math.log(2.0)], [math.log(3.0)]])
    # lambda = 1: exp(A) = 1, 2, 3 -> 3 * (1, 2, 3) / 6
    th.testing.assert_close(awac_weights(advantages, 1.0, None), th.tensor([[0.5], [1.0], [1.5]]))
    # lambda = 0.5: exp(2 A) = 1, 4, 9 -> 3 * (1, 4, 9) / 14
    th.testing.assert_close(awac_weights(advantages, 0.5, None), th.tensor([[3 / 14], [12 / 14], [27 / 14]]))
    th.testing.assert_close(awac_weights(advantages, 1.0, 1.2), th.tensor([[0.5], [1.0], [1.2]]))
    # a shift of every advantage (a biased V) changes nothing: only differences count
    th.testing.assert_close(awac_weights(advantages + 100.0, 1.0, None), th.tensor([[0.5], [1.0], [1.5]]))


def test_awac_has_no_entropy_term_and_checks_its_arguments(point_env):
    assert small_awac(point_env).ent_coef_tensor.item() == 0.0
    with pytest.raises(ValueError, match="entropy"):
        small_awac(point_env, ent_coef="auto")
    with pytest.raises(ValueError, match="awac_lambda"):
        small_awac(point_env, awac_lambda=0.0)
    with pytest.raises(ValueError, match="MCReturnReplayBuffer"):
        small_awac(point_env, use_mcac=True, replay_buffer_class=ReplayBuffer)
    assert isinstance(small_awac(point_env, use_mcac=True).replay_buffer, MCReturnReplayBuffer)


def test_pretrain_moves_the_actor_to_the_demo_actions_and_leaves_the_timesteps(point_env):
    model = small_awac(point_env, learning_rate=3e-3)
    with pytest.raises(ValueError, match="demo"):
        model.pretrain(10)
    states = add_demo(model, point_env)
    before = demo_log_prob(model, states)
    model.pretrain(200)
    after = demo_log_prob(model, states)
    assert after > before + 1.0
    assert model.num_timesteps == 0 and model._n_updates == 200
    with th.no_grad():
        actions = model.actor(th.as_tensor(states), deterministic=True).numpy()
    np.testing.assert_allclose(actions, np.broadcast_to(DEMO_ACTION, actions.shape), atol=0.15)
    # the online phase configures its own logger over the pre-training's
    model.learn(60)
    assert model.num_timesteps == 60 and "awac/advantage_mean" in model.logger.name_to_value


@pytest.mark.parametrize("use_mcac", [False, True])
def test_awac_trains_saves_and_loads(point_env, tmp_path, use_mcac):
    model = small_awac(point_env, use_mcac=use_mcac, awac_lambda=0.5)
    add_demo(model, point_env)
    model.pretrain(20)
    model.learn(300)
    assert model.num_timesteps == 300
    logged = model.logger.name_to_value
    assert np.isfinite(logged["train/actor_loss"]) and np.isfinite(logged["train/critic_loss"])
    assert ("mcac/mc_active_fraction" in logged) == use_mcac
    model.save(tmp_path / "awac.zip")
    loaded = AWAC.load(tmp_path / "awac.zip", env=point_env, device="cpu")
    assert loaded.use_mcac == use_mcac and loaded.awac_lambda == 0.5 and loaded.ent_coef_tensor.item() == 0.0
    assert isinstance(loaded.replay_buffer, MCReturnReplayBuffer) == use_mcac
    obs = np.array([0.5, -0.3], dtype=np.float32)
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    loaded.learn(60)
