"""The random-number state of a run, captured into a checkpoint and put back on resume."""

from __future__ import annotations

import random
from typing import Any

import numpy as np
import torch as th


def _generator_state(generator: Any) -> dict[str, Any] | None:
    return None if generator is None else generator.bit_generator.state


def _generator_from(state: dict[str, Any]) -> np.random.Generator:
    bit_generator = getattr(np.random, state["bit_generator"])()  # PCG64 for default_rng and Gymnasium
    bit_generator.state = state
    return np.random.Generator(bit_generator)


def capture_rng(*, task_env: Any, model: Any) -> dict[str, Any]:
    """The random-number state a resumed run continues from.

    Python's ``random``, NumPy's global generator (SB3's replay sampling, action noise), torch's
    CPU and CUDA generators (SAC's action sampling, minibatch noise), the training task env's
    placement generator and Gymnasium ``np_random``, and the model's action-space generator
    (random actions before ``learning_starts``).

    :param task_env: the unwrapped training :class:`~wayex.tasks.TaskEnv`.
    :param model: the SB3 model.
    """
    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": th.get_rng_state(),
        "cuda": th.cuda.get_rng_state_all() if th.cuda.is_available() else None,
        "placement": _generator_state(getattr(task_env, "_placement_rng", None)),
        "env_np_random": _generator_state(getattr(task_env, "_np_random", None)),
        "action_space": _generator_state(getattr(model.action_space, "_np_random", None)),
    }


def restore_rng(state: dict[str, Any], *, task_env: Any, model: Any) -> None:
    """Put back what :func:`capture_rng` saved.

    :param state: its output.
    :param task_env: the unwrapped training task env of the resumed run.
    :param model: the resumed SB3 model.
    """
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    th.set_rng_state(state["torch"])
    if state.get("cuda") is not None and th.cuda.is_available() and len(state["cuda"]) == th.cuda.device_count():
        th.cuda.set_rng_state_all(state["cuda"])
    if state.get("placement") is not None:
        task_env._placement_rng = _generator_from(state["placement"])
    if state.get("env_np_random") is not None:
        task_env._np_random = _generator_from(state["env_np_random"])
    if state.get("action_space") is not None:
        model.action_space._np_random = _generator_from(state["action_space"])
