"""A run's curricula behind one protocol, so that the assembly, the checkpoints and resume loop
over them instead of naming each one.

A :class:`Curriculum` wraps the training env, gives its SB3 callbacks, and saves and restores its
state. Its state goes into a checkpoint's ``state.pkl`` under its ``state_key``, or, where it has a
``state_file``, into that JSON file of the checkpoint and of the run folder (knowledge expansion's
``curriculum_state.json``, which ``wayex eval`` reads for the trained sigma).
"""

from __future__ import annotations

from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from wayex.curriculum import (
    DemoStartConfig, DemoStartEntropyCallback, DemoStartSchedule, ExpansionConfig, KnowledgeExpansionCallback, SigmaSchedule,
)
from wayex.demo import Demonstration
from wayex.errors import ConfigError, DemoError
from wayex.forward_curriculum import ForwardCurriculumCallback, ForwardCurriculumConfig, PlacementPool
from wayex.training.config import TrainConfig
from wayex.training.folder import CURRICULUM_FILE
from wayex.wrappers import DemoStartWrapper, ForwardPlacementWrapper

FORWARD_FILE = "forward_curriculum.json"
"""The forward curriculum's state in the run folder and its checkpoints: its pool, each placement's
recent outcomes, the share it takes."""


class Stateful(Protocol):
    """A part of a run whose state a checkpoint keeps."""

    state_key: str
    """The key of its state in a checkpoint's ``state.pkl``."""
    state_file: str | None
    """The JSON file that holds its state instead, in the checkpoint and in the run folder (None: ``state.pkl``)."""

    def state_dict(self) -> dict[str, Any]:
        """Its state, as plain data."""

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`'s output.

        :param state: a :meth:`state_dict` output.
        """


class Curriculum(Stateful, Protocol):
    """A schedule of where the training episodes start, moved as the agent learns."""

    def wrap_env(self, env: gym.Env) -> gym.Env:
        """The training task env as this curriculum runs it (the env itself where it needs no wrapper).

        :param env: the training task env, maybe wrapped by the curricula before this one.
        """

    def callbacks(self) -> list[BaseCallback]:
        """The SB3 callbacks that move it as training goes."""


class KnowledgeExpansion:
    """Knowledge expansion (§III-E, Eq. 4): the start/goal noise sigma grows while the agent succeeds.

    :param config: the sigma rule's constants.
    """

    state_key = "expansion"
    state_file: str | None = CURRICULUM_FILE

    def __init__(self, *, config: ExpansionConfig) -> None:
        self.schedule = SigmaSchedule(config)
        self._env: gym.Env | None = None

    def wrap_env(self, env: gym.Env) -> gym.Env:
        """Nothing to wrap: sigma, its unit and the full-distribution share are the task env's own;
        they are set now, as the next reset reads them.

        :param env: the training task env.
        """
        self._env = env
        self._env.unwrapped.set_sigma_unit(self.schedule.config.sigma_unit)  # type: ignore[attr-defined]
        self._env.unwrapped.set_full_share(self.schedule.config.full_share)  # type: ignore[attr-defined]
        self._set_sigma()
        return env

    def _set_sigma(self) -> None:
        # SB3 resets the env in learn() before any callback's on_training_start: sigma (the initial
        # one, or one restored from a checkpoint) must be on the env for that first episode already
        if self._env is not None:
            self._env.unwrapped.set_sigma(self.schedule.sigma)  # type: ignore[attr-defined]

    def callbacks(self) -> list[BaseCallback]:
        """:class:`~wayex.curriculum.KnowledgeExpansionCallback`."""
        return [KnowledgeExpansionCallback(self.schedule)]

    def state_dict(self) -> dict[str, Any]:
        """sigma and the open episode window."""
        return self.schedule.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore sigma and the window, and put sigma on the env.

        :param state: a :meth:`state_dict` output.
        """
        self.schedule.load_state_dict(state)
        self._set_sigma()


class DemoStarts:
    """The demo-start curriculum (``--demo-starts``; not in the paper): a share of the episodes
    starts from a later demo state, moved back towards the demo's start as the agent learns.

    :param config: the curriculum's constants.
    :param demo: the run's demonstration, with its simulator states.
    :param seed: seed of the wrapper's draws.
    """

    state_key = "demo_starts"
    state_file: str | None = None

    def __init__(self, *, config: DemoStartConfig, demo: Demonstration, seed: int) -> None:
        self.schedule = DemoStartSchedule(config, num_states=demo.num_states)
        self.demo = demo
        self.seed = seed
        self.target_entropy = config.target_entropy
        self.wrapper: DemoStartWrapper | None = None

    def wrap_env(self, env: gym.Env) -> gym.Env:
        """:class:`~wayex.wrappers.DemoStartWrapper` around ``env``.

        :param env: the training task env.
        """
        self.wrapper = DemoStartWrapper(env, self.demo, self.schedule, seed=self.seed)
        return self.wrapper

    def callbacks(self) -> list[BaseCallback]:
        """:class:`~wayex.curriculum.DemoStartEntropyCallback` where a target entropy is given."""
        return [] if self.target_entropy is None else [DemoStartEntropyCallback(self.schedule, self.target_entropy)]

    def state_dict(self) -> dict[str, Any]:
        """The schedule and the wrapper's generator."""
        if self.wrapper is None:
            raise RuntimeError("DemoStarts.state_dict() before wrap_env()")
        return {"schedule": self.schedule.state_dict(), "rng": self.wrapper.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`.

        :param state: a :meth:`state_dict` output.
        """
        if self.wrapper is None:
            raise RuntimeError("DemoStarts.load_state_dict() before wrap_env()")
        self.schedule.load_state_dict(state["schedule"])
        self.wrapper.rng.bit_generator.state = state["rng"]


class ForwardCurriculum:
    """The forward curriculum (``--forward-share``; not in the paper): a share of the episodes, moved
    with the agent's success, at a pool of placements from the task's full distribution, those at
    the edge of the policy's ability first (:mod:`wayex.forward_curriculum`).

    :param config: the curriculum's constants.
    :param placements: the pool, from :meth:`~wayex.tasks.base.TaskEnv.full_placements`.
    :param seed: seed of the wrapper's draws.
    """

    state_key = "forward"
    state_file: str | None = FORWARD_FILE

    def __init__(self, *, config: ForwardCurriculumConfig, placements: np.ndarray, seed: int) -> None:
        self.pool = PlacementPool(config, placements=placements)
        self.seed = seed
        self.wrapper: ForwardPlacementWrapper | None = None

    def wrap_env(self, env: gym.Env) -> gym.Env:
        """:class:`~wayex.wrappers.ForwardPlacementWrapper` around ``env`` (outside the demo-start one).

        :param env: the training task env, maybe wrapped by the demo-start curriculum.
        """
        self.wrapper = ForwardPlacementWrapper(env, self.pool, seed=self.seed)
        return self.wrapper

    def callbacks(self) -> list[BaseCallback]:
        """:class:`~wayex.forward_curriculum.ForwardCurriculumCallback` (its TensorBoard scalars)."""
        return [ForwardCurriculumCallback(self.pool)]

    def state_dict(self) -> dict[str, Any]:
        """The pool's state and the wrapper's generator."""
        if self.wrapper is None:
            raise RuntimeError("ForwardCurriculum.state_dict() before wrap_env()")
        return {"pool": self.pool.state_dict(), "rng": self.wrapper.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`.

        :param state: a :meth:`state_dict` output.
        """
        if self.wrapper is None:
            raise RuntimeError("ForwardCurriculum.load_state_dict() before wrap_env()")
        self.pool.load_state_dict(state["pool"])
        self.wrapper.rng.bit_generator.state = state["rng"]


def _demo_starts(config: TrainConfig, demo: Demonstration, env: Any) -> DemoStarts | None:
    """The run's demo-start curriculum, or None where ``--demo-starts`` is off.

    :raises DemoError: if the demo cannot give the env its states.
    """
    starts = config.demo_starts
    if starts is None:
        return None
    probe = env.simulator_state()
    if probe is None:
        raise ConfigError(f"--demo-starts: {config.task!r} cannot restore a simulator state (the Meta-World, Fetch and robosuite tasks can)")
    if demo.simulator_states is None:
        raise DemoError(
            f"--demo-starts {starts.probability:g} (given, the wayex preset's recipe, or the task's own: `wayex tasks`) needs the demo's "
            f"simulator states, and this demo (source {demo.source!r}) has none: record one with "
            f"`wayex demo record {config.task}`, leave --demo out to record it, or give --demo-starts 0 to train without it"
        )
    if demo.simulator_states.shape[1] != probe.size:
        raise DemoError(
            f"--demo-starts: the demo's simulator states have {demo.simulator_states.shape[1]} entries, "
            f"{config.task!r} has {probe.size}: it was recorded on another task or version; record it again"
        )
    return DemoStarts(config=starts, demo=demo, seed=config.seed + 2)


def build_curricula(config: TrainConfig, demo: Demonstration, env: Any) -> list[Curriculum]:
    """The curricula a config asks for, in the order they wrap the env and their callbacks run.

    :param config: the run's config.
    :param demo: the demonstration that gives the start/goal.
    :param env: the training task env.
    :raises DemoError: if ``--demo-starts`` is on and the demo cannot give the env its states.
    """
    curricula: list[Curriculum] = []
    if config.expansion is not None:
        curricula.append(KnowledgeExpansion(config=config.expansion))
    starts = _demo_starts(config, demo, env)
    if starts is not None:
        curricula.append(starts)
    if config.forward is not None:  # last: it wraps the demo starts, whose episodes it leaves alone
        placements = env.full_placements(config.forward.pool, seed=config.seed + 3)
        curricula.append(ForwardCurriculum(config=config.forward, placements=placements, seed=config.seed + 4))
    return curricula


def sigma_schedule(curricula: list[Curriculum]) -> SigmaSchedule | None:
    """Knowledge expansion's state among ``curricula`` (for the sigma the evaluations and the summary report).

    :param curricula: a run's curricula.
    """
    return next((c.schedule for c in curricula if isinstance(c, KnowledgeExpansion)), None)


def demo_start_schedule(curricula: list[Curriculum]) -> DemoStartSchedule | None:
    """The demo-start curriculum's state among ``curricula`` (for the start the evaluations report).

    :param curricula: a run's curricula.
    """
    return next((c.schedule for c in curricula if isinstance(c, DemoStarts)), None)


def forward_pool(curricula: list[Curriculum]) -> PlacementPool | None:
    """The forward curriculum's pool among ``curricula`` (for the share the evaluations and the progress bar report).

    :param curricula: a run's curricula.
    """
    return next((c.pool for c in curricula if isinstance(c, ForwardCurriculum)), None)
