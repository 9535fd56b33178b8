from __future__ import annotations

import copy

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.vec_env import DummyVecEnv

from wayex.algorithms.colored_noise import ColoredNoise, colored_sequences
from wayex.algorithms.sac_loop import CriticTargetSAC

TINY = dict(learning_starts=0, batch_size=32, buffer_size=500, seed=0, policy_kwargs=dict(net_arch=[16, 16]))


def _lag_correlation(x: np.ndarray, lag: int) -> float:
    return float(np.mean(x[..., lag:] * x[..., :-lag]))


@pytest.mark.parametrize("length", [150, 151])
@pytest.mark.parametrize("beta", [0.0, 1.0, 2.0])
def test_colored_sequences_have_unit_variance_for_every_color(rng, beta, length):
    samples = colored_sequences(beta, (3000,), length, rng)
    assert samples.shape == (3000, length)
    assert abs(samples.var() - 1.0) < 0.05


def test_white_noise_is_uncorrelated_and_pink_and_red_hold_their_direction(rng):
    white, pink, red = (colored_sequences(beta, (2000,), 150, rng) for beta in (0.0, 1.0, 2.0))
    assert abs(_lag_correlation(white, 1)) < 0.02
    assert 0.5 < _lag_correlation(pink, 1) < _lag_correlation(red, 1)
    # over five steps (a lift of a centimetre) pink keeps a third of its direction, white none
    assert _lag_correlation(pink, 5) > 0.3 and abs(_lag_correlation(white, 5)) < 0.02


@pytest.mark.parametrize("beta", [0.0, 1.0, 2.0])
def test_the_power_spectrum_falls_as_one_over_f_to_the_beta(rng, beta):
    samples = colored_sequences(beta, (2000,), 256, rng)
    power = np.mean(np.abs(np.fft.rfft(samples, axis=-1)) ** 2, axis=0)
    frequencies = np.fft.rfftfreq(256)
    slope = np.polyfit(np.log(frequencies[1:-1]), np.log(power[1:-1]), 1)[0]
    assert slope == pytest.approx(-beta, abs=0.1)


def test_the_noise_is_seeded_steps_one_action_at_a_time_and_restarts_each_sequence():
    first, second = (ColoredNoise(beta=1.0, action_dim=3, sequence_length=4, n_envs=2, seed=7) for _ in range(2))
    draws = [first.sample() for _ in range(4)]
    assert all(d.shape == (2, 3) for d in draws)
    np.testing.assert_array_equal(np.stack(draws), np.stack([second.sample() for _ in range(4)]))
    # one sequence per env and dimension, read in order
    np.testing.assert_array_equal(np.stack(draws, axis=-1)[0], colored_sequences(1.0, (3,), 4, np.random.default_rng(7)))
    fifth = first.sample()  # past the sequence's end: a new one, not the old one again
    assert not np.allclose(fifth, draws[0])
    first.reset(0)
    assert first._positions.tolist() == [0, 1]


@pytest.mark.parametrize(
    "kwargs, message",
    [(dict(beta=-1.0), "beta >= 0"), (dict(beta=float("nan")), "beta >= 0"), (dict(action_dim=0), "action_dim"),
     (dict(sequence_length=1), "sequence_length")],
)
def test_bad_noise_arguments_are_refused(kwargs, message):
    arguments = {**dict(beta=1.0, action_dim=2, sequence_length=10), **kwargs}
    with pytest.raises(ValueError, match=message):
        ColoredNoise(**arguments)


def test_rollout_actions_are_the_policys_mean_and_std_with_the_colored_noise(point_env):
    model = CriticTargetSAC("MlpPolicy", DummyVecEnv([lambda: point_env]), noise_color=1.0, noise_sequence_length=20, **TINY)
    model._last_obs = model.env.reset()
    model._sample_action(learning_starts=0)  # builds the noise source
    noise = copy.deepcopy(model._colored_noise)
    action, buffer_action = model._sample_action(learning_starts=0)
    observation, _ = model.policy.obs_to_tensor(model._last_obs)
    with th.no_grad():
        mean, log_std, _ = model.actor.get_action_dist_params(observation)
    expected = np.tanh((mean + log_std.exp() * th.as_tensor(noise.sample(), dtype=mean.dtype)).numpy())
    np.testing.assert_allclose(buffer_action, expected, rtol=1e-6)
    np.testing.assert_allclose(action, model.policy.unscale_action(expected), rtol=1e-6)


def test_the_warm_up_keeps_uniform_random_actions(point_env):
    model = CriticTargetSAC("MlpPolicy", DummyVecEnv([lambda: point_env]), noise_color=1.0, **TINY)
    model._last_obs = model.env.reset()
    model._sample_action(learning_starts=10)
    assert model._colored_noise is None


def test_an_episode_end_starts_that_envs_next_sequence(point_env, monkeypatch):
    model = CriticTargetSAC("MlpPolicy", DummyVecEnv([lambda: point_env]), noise_color=1.0, noise_sequence_length=150, **TINY)
    resets = []
    original = ColoredNoise.reset
    monkeypatch.setattr(ColoredNoise, "reset", lambda self, env: (resets.append((env, int(self._positions[env]))), original(self, env)))
    model.learn(60)  # the point task's episodes last at most 20 steps: at least two ended
    ended = [position for env, position in resets[1:]]  # the first is the source's own start
    assert len(ended) >= 2 and all(0 < position <= 20 for position in ended)
    assert model._colored_noise._positions[0] <= 20


def test_the_noise_color_is_saved_and_its_generator_is_not(point_env, tmp_path):
    model = CriticTargetSAC("MlpPolicy", DummyVecEnv([lambda: point_env]), noise_color=2.0, noise_sequence_length=30, **TINY)
    model.learn(40)
    model.save(tmp_path / "model.zip")
    loaded = CriticTargetSAC.load(tmp_path / "model.zip", env=DummyVecEnv([lambda: point_env]))
    assert loaded.noise_color == 2.0 and loaded.noise_sequence_length == 30
    assert getattr(loaded, "_colored_noise", None) is None  # a fresh source, drawn on the first rollout
    loaded.learn(10, reset_num_timesteps=False)
    assert loaded._colored_noise.beta == 2.0 and loaded._colored_noise.sequence_length == 30


@pytest.mark.parametrize("kwargs, message", [(dict(noise_color=-0.5), ">= 0"), (dict(noise_color=1.0, use_sde=True), "choose one")])
def test_bad_colors_are_refused_by_the_algorithm(point_env, kwargs, message):
    with pytest.raises(ValueError, match=message):
        CriticTargetSAC("MlpPolicy", DummyVecEnv([lambda: point_env]), **{**TINY, **kwargs})
