"""Temporally correlated Gaussian noise for a stochastic policy's rollouts (colored noise).

SAC samples each action's noise independently of the last (white noise). Where a task needs the
same deviation held for several steps (lift a grasped object by a centimetre: five steps of the
same z push), independent noise averages itself away. Colored noise has a power spectrum
``1/f**beta``: ``beta = 0`` is white, ``beta = 1`` pink, ``beta = 2`` red (a random walk in
frequency, like Ornstein-Uhlenbeck noise). Eberhard et al., "Pink Noise Is All You Need: Colored
Noise Exploration in Deep Reinforcement Learning" (ICLR 2023) found pink the best default for SAC.

Each env draws one sequence of ``sequence_length`` unit-variance samples per action dimension
(Timmer and Koenig, 1995: random Fourier amplitudes scaled by ``f**(-beta/2)``), steps through it
one action at a time, and draws a new one at the end of its episode or of the sequence.

>>> noise = ColoredNoise(beta=1.0, action_dim=2, sequence_length=150, n_envs=1, seed=0)
>>> noise.sample().shape
(1, 2)
"""

from __future__ import annotations

import numpy as np


def colored_sequences(beta: float, shape: tuple[int, ...], length: int, rng: np.random.Generator) -> np.ndarray:
    """Gaussian sequences with power spectrum ``1/f**beta`` and unit variance, along the last axis.

    The lowest frequency is ``1 / length``: the sequence has no content slower than itself.

    :param beta: the spectrum's exponent (0 white, 1 pink, 2 red); >= 0.
    :param shape: the leading shape (one sequence per entry).
    :param length: samples per sequence; >= 2.
    :param rng: the generator to draw from.
    :return: array of shape ``shape + (length,)``.
    """
    frequencies = np.fft.rfftfreq(length)
    frequencies[0] = 1.0 / length
    amplitude = frequencies ** (-beta / 2.0)
    real = rng.normal(size=shape + (len(frequencies),)) * amplitude
    imaginary = rng.normal(size=shape + (len(frequencies),)) * amplitude
    # a real signal: the zero-frequency term (and the Nyquist term of an even length) has no phase
    imaginary[..., 0] = 0.0
    real[..., 0] *= np.sqrt(2.0)
    if length % 2 == 0:
        imaginary[..., -1] = 0.0
        real[..., -1] *= np.sqrt(2.0)
    # the expected variance of the inverse transform, so that every beta gives unit variance
    weights = amplitude.copy()
    if length % 2 == 0:
        weights[-1] *= np.sqrt(2.0) / 2.0
    weights[0] *= np.sqrt(2.0) / 2.0
    std = 2.0 * np.sqrt(np.sum(weights**2)) / length
    return np.fft.irfft(real + 1j * imaginary, n=length, axis=-1) / std


class ColoredNoise:
    """A colored-noise source for ``n_envs`` envs, one action per call.

    :param beta: the spectrum's exponent: 0 white, 1 pink, 2 red; >= 0.
    :param action_dim: the action's size.
    :param sequence_length: samples drawn at a time per env (the task's episode length: the
        slowest correlation is one episode).
    :param n_envs: parallel envs.
    :param seed: the generator's seed (None: fresh entropy).
    """

    def __init__(self, *, beta: float, action_dim: int, sequence_length: int, n_envs: int = 1, seed: int | None = None) -> None:
        if not np.isfinite(beta) or beta < 0:
            raise ValueError(f"colored noise needs beta >= 0 (0 white, 1 pink, 2 red), got {beta}")
        if action_dim < 1 or n_envs < 1:
            raise ValueError(f"colored noise needs action_dim >= 1 and n_envs >= 1, got {action_dim} and {n_envs}")
        if sequence_length < 2:
            raise ValueError(f"colored noise needs sequence_length >= 2 (the episode length), got {sequence_length}")
        self.beta = float(beta)
        self.action_dim = action_dim
        self.sequence_length = sequence_length
        self.n_envs = n_envs
        self._rng = np.random.default_rng(seed)
        self._sequences = np.empty((n_envs, action_dim, sequence_length))
        self._positions = np.zeros(n_envs, dtype=np.int64)
        for env in range(n_envs):
            self.reset(env)

    def reset(self, env: int) -> None:
        """Start env ``env`` on a new sequence (at its episode's start)."""
        self._sequences[env] = colored_sequences(self.beta, (self.action_dim,), self.sequence_length, self._rng)
        self._positions[env] = 0

    def sample(self) -> np.ndarray:
        """The next noise of every env, shape ``(n_envs, action_dim)``."""
        for env in np.flatnonzero(self._positions >= self.sequence_length):
            self.reset(int(env))
        noise = self._sequences[np.arange(self.n_envs), :, self._positions]
        self._positions += 1
        return noise
