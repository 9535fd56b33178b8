"""Shared fixtures: one torch thread, a seeded rng, and a fast fake task env for unit tests."""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

from wayex.tasks.base import TaskEnv, TaskSpec

torch.set_num_threads(1)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


POINT_SPEC = TaskSpec(
    task_id="point",
    family="fake",
    episode_length=20,
    feature_names=("dx", "dy"),
    feature_scale=(1.0, 1.0),
    placement_names=("start_x", "start_y"),
    description="a point that moves to the origin (tests only)",
)


class PointTaskEnv(TaskEnv):
    """A 2-D point that must reach the origin; the placement is its start. Milliseconds per episode."""

    metadata = {"render_modes": []}

    def __init__(self, seed: int | None = None) -> None:
        super().__init__()
        self.spec_ = POINT_SPEC
        self.observation_space = gym.spaces.Box(-2.0, 2.0, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._pos = np.zeros(2)
        self._steps = 0
        self._seed_placement(seed)

    @property
    def placement_low(self) -> np.ndarray:
        return np.array([-1.0, -1.0])

    @property
    def placement_high(self) -> np.ndarray:
        return np.array([1.0, 1.0])

    @property
    def current_placement(self) -> np.ndarray:
        return self._start.copy()

    def features(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation, dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._seed_placement(seed)
        self._start = self.sample_placement()
        self._pos = self._start.copy()
        self._steps = 0
        return self._pos.astype(np.float32), {"features": self._pos.copy(), "is_success": False}

    def step(self, action):
        self._pos = np.clip(self._pos + 0.1 * np.asarray(action, dtype=np.float64), -2.0, 2.0)
        self._steps += 1
        success = bool(np.linalg.norm(self._pos) < 0.1)
        truncated = not success and self._steps >= self.spec_.episode_length
        info = {"features": self._pos.copy(), "is_success": success, "dense_reward": -float(np.linalg.norm(self._pos))}
        return self._pos.astype(np.float32), 0.0 if success else -1.0, success, truncated, info


@pytest.fixture
def point_env() -> PointTaskEnv:
    env = PointTaskEnv(seed=0)
    env.set_placement("demo", np.array([0.8, 0.0]))
    return env


@pytest.fixture
def point_demo_states() -> np.ndarray:
    """A straight demo from (0.8, 0) to the origin in 0.1 steps (9 states)."""
    return np.stack([np.linspace(0.8, 0.0, 9), np.zeros(9)], axis=1)
