from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv

from wayex.algorithms.mcac import MCACSAC, MCReturnReplayBuffer, mcac_target

GAMMA = 0.9


def make_buffer(size: int = 16, n_envs: int = 1, **kw) -> MCReturnReplayBuffer:
    return MCReturnReplayBuffer(
        size * n_envs,
        gym.spaces.Box(-100, 100, shape=(1,), dtype=np.float32),
        gym.spaces.Box(-1, 1, shape=(1,), dtype=np.float32),
        device="cpu",
        n_envs=n_envs,
        gamma=GAMMA,
        **kw,
    )


def add_episode(buffer: MCReturnReplayBuffer, first_id: int, rewards: list[float], end: str | None) -> None:
    """One episode of env 0 whose observations are ids first_id, first_id + 1, ...; end: terminated, truncated or None."""
    for t, r in enumerate(rewards):
        last = t == len(rewards) - 1 and end is not None
        obs = np.array([[first_id + t]], dtype=np.float32)
        # as the demo helper will: done on the last step, TimeLimit.truncated telling why
        buffer.add(obs, obs + 1, np.zeros((1, 1)), np.array([r]), np.array([last]),
                   [{"TimeLimit.truncated": last and end == "truncated"}])


def stored(buffer: MCReturnReplayBuffer, n: int = 512) -> dict[float, dict[str, float]]:
    """Sampled transitions keyed by observation id, each sample checked against the others of its id."""
    np.random.seed(0)
    data = buffer.sample(n)
    rows: dict[float, dict[str, float]] = {}
    for i in range(n):
        row = {
            "reward": data.rewards[i, 0].item(),
            "next": data.next_observations[i, 0].item(),
            "G": data.mc_returns[i, 0].item(),
            "tail": data.tail_discounts[i, 0].item(),
            "tail_obs": data.tail_observations[i, 0].item(),
            "valid": data.mc_valid[i, 0].item(),
        }
        rows.setdefault(data.observations[i, 0].item(), row)
        assert rows[data.observations[i, 0].item()] == row
    return rows


def test_a_terminated_episode_is_not_bootstrapped():
    buffer = make_buffer()
    add_episode(buffer, 0, [1.0, 2.0, 3.0], "terminated")
    rows = stored(buffer)
    assert sorted(rows) == [0.0, 1.0, 2.0]
    # G_2 = 3; G_1 = 2 + .9 * 3 = 4.7; G_0 = 1 + .9 * 4.7 = 5.23
    assert [rows[i]["G"] for i in (0.0, 1.0, 2.0)] == pytest.approx([5.23, 4.7, 3.0])
    assert [rows[i]["tail"] for i in rows] == [0.0, 0.0, 0.0]
    assert all(row["valid"] == 1.0 for row in rows.values())
    assert buffer.sample(8).dones.max() == 1.0


def test_a_truncated_episode_bootstraps_from_its_last_next_observation():
    buffer = make_buffer()
    add_episode(buffer, 0, [1.0, 2.0, 3.0], "truncated")
    rows = stored(buffer)
    assert [rows[i]["G"] for i in (0.0, 1.0, 2.0)] == pytest.approx([5.23, 4.7, 3.0])
    # gamma^(L - t) with L = 3
    assert [rows[i]["tail"] for i in (0.0, 1.0, 2.0)] == pytest.approx([0.729, 0.81, 0.9])
    assert all(row["tail_obs"] == 3.0 for row in rows.values())
    assert buffer.sample(8).dones.max() == 0.0


def test_without_timeout_handling_a_time_out_is_a_termination():
    buffer = make_buffer(handle_timeout_termination=False)
    add_episode(buffer, 0, [1.0, 2.0], "truncated")
    assert all(row["tail"] == 0.0 and row["valid"] == 1.0 for row in stored(buffer).values())


def test_an_unfinished_episode_has_no_mc_bound_until_it_ends():
    buffer = make_buffer()
    add_episode(buffer, 0, [1.0, 2.0], None)
    assert all(row["valid"] == 0.0 for row in stored(buffer).values())
    obs = np.array([[2.0]], dtype=np.float32)
    buffer.add(obs, obs + 1, np.zeros((1, 1)), np.array([3.0]), np.array([True]), [{"TimeLimit.truncated": False}])
    rows = stored(buffer)
    assert [rows[i]["G"] for i in (0.0, 1.0, 2.0)] == pytest.approx([5.23, 4.7, 3.0])
    assert all(row["valid"] == 1.0 for row in rows.values())


def test_a_broken_chain_of_observations_abandons_the_pending_episode():
    # e.g. learn() reset the env mid-episode: the old transitions must not join the new episode
    buffer = make_buffer()
    add_episode(buffer, 0, [1.0, 2.0], None)
    add_episode(buffer, 10, [5.0], "terminated")
    rows = stored(buffer)
    assert rows[0.0]["valid"] == rows[1.0]["valid"] == 0.0
    assert rows[10.0]["G"] == 5.0 and rows[10.0]["valid"] == 1.0


def test_a_chain_of_float64_observations_computed_twice_stays_one_episode():
    buffer = make_buffer()
    for t in range(3):
        obs = np.array([[0.1 * t]])
        buffer.add(obs, obs + 0.1, np.zeros((1, 1)), np.array([1.0]), np.array([t == 2]), [{"TimeLimit.truncated": False}])
    np.testing.assert_allclose(buffer.mc_returns[:3, 0], [2.71, 1.9, 1.0], rtol=1e-6)
    assert buffer.mc_valid[:3, 0].tolist() == [1.0, 1.0, 1.0]


def test_wrap_around_keeps_the_returns_of_surviving_transitions_and_forgets_overwritten_ones():
    buffer = make_buffer(size=4)
    add_episode(buffer, 0, [1.0, 2.0, 3.0], "terminated")  # cells 0-2
    add_episode(buffer, 10, [1.0, 1.0, 1.0], "truncated")  # cells 3, 0, 1
    rows = stored(buffer)
    assert sorted(rows) == [2.0, 10.0, 11.0, 12.0]
    assert rows[2.0]["G"] == pytest.approx(3.0)
    assert [rows[i]["G"] for i in (10.0, 11.0, 12.0)] == pytest.approx([2.71, 1.9, 1.0])
    assert [rows[i]["tail"] for i in (10.0, 11.0, 12.0)] == pytest.approx([0.729, 0.81, 0.9])
    # a new, running episode overwrites cell 2: its cell must not keep the old episode's return
    add_episode(buffer, 20, [7.0], None)
    rows = stored(buffer)
    assert rows[20.0]["valid"] == 0.0 and 2.0 not in rows


def test_an_episode_longer_than_the_buffer_keeps_the_returns_of_what_is_still_stored():
    buffer = make_buffer(size=4)
    add_episode(buffer, 0, [1.0, 1.0, 1.0, 1.0, 1.0, 2.0], "truncated")
    rows = stored(buffer)
    assert sorted(rows) == [2.0, 3.0, 4.0, 5.0]
    # G_5 = 2; G_4 = 1 + 1.8 = 2.8; G_3 = 1 + 2.52 = 3.52; G_2 = 1 + 3.168 = 4.168; tails gamma^(6 - t)
    assert [rows[i]["G"] for i in (2.0, 3.0, 4.0, 5.0)] == pytest.approx([4.168, 3.52, 2.8, 2.0])
    assert [rows[i]["tail"] for i in (2.0, 3.0, 4.0, 5.0)] == pytest.approx([0.6561, 0.729, 0.81, 0.9])
    assert all(row["tail_obs"] == 6.0 for row in rows.values())


def test_two_envs_keep_their_episodes_apart():
    buffer = make_buffer(n_envs=2)
    # env 0: ids 0, 1 terminated at step 1, then a running episode from id 5; env 1: ids 100-102 truncated at step 2
    steps = [
        ((0.0, 100.0), (1.0, 2.0), (False, False), (False, False)),
        ((1.0, 101.0), (3.0, 4.0), (True, False), (False, False)),
        ((5.0, 102.0), (5.0, 6.0), (False, True), (False, True)),
    ]
    for ids, rewards, dones, truncs in steps:
        obs = np.array([[ids[0]], [ids[1]]], dtype=np.float32)
        buffer.add(obs, obs + 1, np.zeros((2, 1)), np.array(rewards), np.array(dones),
                   [{"TimeLimit.truncated": t} for t in truncs])
    rows = stored(buffer)
    assert sorted(rows) == [0.0, 1.0, 5.0, 100.0, 101.0, 102.0]
    assert rows[0.0]["G"] == pytest.approx(1.0 + 0.9 * 3.0) and rows[1.0]["G"] == pytest.approx(3.0)
    assert rows[0.0]["tail"] == rows[1.0]["tail"] == 0.0
    assert rows[5.0]["valid"] == 0.0
    assert [rows[i]["G"] for i in (100.0, 101.0, 102.0)] == pytest.approx([2.0 + 0.9 * 4.0 + 0.81 * 6.0, 4.0 + 5.4, 6.0])
    assert [rows[i]["tail"] for i in (100.0, 101.0, 102.0)] == pytest.approx([0.729, 0.81, 0.9])
    assert all(rows[i]["tail_obs"] == 103.0 for i in (100.0, 101.0, 102.0))
    assert all(rows[i]["reward"] == r for i, r in ((0.0, 1.0), (101.0, 4.0), (5.0, 5.0)))


def test_the_target_is_the_bellman_target_lifted_to_the_mc_return():
    bellman = th.tensor([[-5.0], [-5.0], [-5.0], [-5.0], [-1.0]])
    mc_returns = th.tensor([[-2.0], [-8.0], [-3.0], [10.0], [-3.0]])
    tail_discounts = th.tensor([[0.0], [0.0], [0.81], [0.0], [0.9]])
    tail_values = th.tensor([[-100.0], [-100.0], [-4.0], [0.0], [float("inf")]])
    mc_valid = th.tensor([[1.0], [1.0], [1.0], [0.0], [1.0]])
    y = mcac_target(bellman, mc_returns, tail_discounts, tail_values, mc_valid)
    # row 0: terminated, MC -2 > -5; row 1: Bellman wins; row 2: -3 + .81 * -4 = -6.24 < -5;
    # row 3: unfinished episode, MC ignored; row 4: an infinite tail value lifts the target
    th.testing.assert_close(y, th.tensor([[-2.0], [-5.0], [-5.0], [-5.0], [float("inf")]]))
    tail_values[2] = 10.0
    th.testing.assert_close(mcac_target(bellman, mc_returns, tail_discounts, tail_values, mc_valid)[2], th.tensor([5.1]))


def test_the_tail_value_of_a_terminated_episode_is_never_read():
    y = mcac_target(th.tensor([[-5.0]]), th.tensor([[-1.0]]), th.tensor([[0.0]]), th.tensor([[float("nan")]]), th.tensor([[1.0]]))
    th.testing.assert_close(y, th.tensor([[-1.0]]))


def test_mcacsac_needs_the_mc_buffer_with_its_own_gamma(point_env):
    with pytest.raises(ValueError, match="MCReturnReplayBuffer"):
        MCACSAC("MlpPolicy", point_env, replay_buffer_class=ReplayBuffer)
    with pytest.raises(ValueError, match="gamma"):
        MCACSAC("MlpPolicy", point_env, gamma=0.9, replay_buffer_kwargs={"gamma": 0.99})
    model = MCACSAC("MlpPolicy", point_env, gamma=0.9, buffer_size=100, policy_kwargs={"net_arch": [8]})
    assert isinstance(model.replay_buffer, MCReturnReplayBuffer) and model.replay_buffer.gamma == 0.9


def small_mcacsac(env, **kw) -> MCACSAC:
    return MCACSAC("MlpPolicy", env, gamma=GAMMA, batch_size=32, learning_starts=50, buffer_size=1000,
                   policy_kwargs={"net_arch": [32, 32]}, seed=0, device="cpu", **kw)


def test_mcacsac_trains_saves_and_loads(point_env, tmp_path):
    model = small_mcacsac(point_env)
    model.learn(300)
    assert model.num_timesteps == 300
    assert model.replay_buffer.mc_valid[: model.replay_buffer.pos].mean() > 0.5
    assert 0.0 <= model.logger.name_to_value["mcac/mc_valid_fraction"] <= 1.0
    model.save(tmp_path / "mcac.zip")
    loaded = MCACSAC.load(tmp_path / "mcac.zip", env=point_env, device="cpu")
    assert isinstance(loaded.replay_buffer, MCReturnReplayBuffer) and loaded.replay_buffer.gamma == GAMMA
    obs = np.array([0.5, -0.3], dtype=np.float32)
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    loaded.learn(60)


def test_mcacsac_lifts_the_critic_to_the_mc_return_of_a_stored_episode(point_env):
    # one terminated episode of +1 rewards: G_0 = (1 - .9^10) / .1 = 6.51; Bellman alone needs ten
    # backups to carry the last reward to s_0, the MC bound gets there at once
    model = small_mcacsac(point_env, ent_coef=0.0, learning_rate=3e-3)
    model.set_logger(configure(None, []))
    states = np.stack([np.linspace(0.0, 1.0, 11), np.zeros(11)], axis=1).astype(np.float32)
    for t in range(10):
        model.replay_buffer.add(states[t][None], states[t + 1][None], np.zeros((1, 2)), np.array([1.0]),
                                np.array([t == 9]), [{"TimeLimit.truncated": False}])
    model.train(150, batch_size=32)
    with th.no_grad():
        q = th.cat(model.critic(th.zeros(1, 2), th.zeros(1, 2)), dim=1).min().item()
    # Bellman alone gets to 1.5 in these 150 steps (seen with mc_valid zeroed); MCAC to 5.7, climbing
    assert 4.5 < q < 7.0


def test_mcacsac_learns_from_two_envs(point_env):
    env_class = type(point_env)
    vec_env = DummyVecEnv([lambda i=i: env_class(seed=i) for i in range(2)])
    model = small_mcacsac(vec_env)
    model.learn(200)
    buffer = model.replay_buffer
    assert buffer.n_envs == 2 and buffer.mc_valid[: buffer.pos].mean(axis=0).min() > 0.5
