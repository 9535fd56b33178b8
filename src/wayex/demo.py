"""Demonstrations: sequences of states (and optionally actions), validated and stored as .npz.

A file holds one or more demonstrations of one task, packed along the time axis:

======================  ================  ====================================================
key                     shape             meaning
======================  ================  ====================================================
``states``              (sum T_i+1, K)    relative state features (the waypoints)
``lengths``             (N,)              T_i + 1, states per demonstration
``placements``          (N, P)            each demo's start/goal placement vector
``seeds``               (N,)              seed of each recorded episode (-1: unknown)
``successes``           (N,)              whether each demo reached the goal
``actions``             (sum T_i, A)      optional; WayEx never reads them
``observations``        (sum T_i+1, O)    optional raw env observations
``simulator_states``    (sum T_i+1, S)    optional full simulator states (``--demo-starts``)
``meta``                ()                JSON: format version, task id, feature names, source
======================  ================  ====================================================

The checks on arrays and on a file's contents live in :mod:`wayex.demo_checks`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from wayex.demo_checks import (  # noqa: F401  (MAX_MAGNITUDE is re-exported)
    MAX_MAGNITUDE,
    as_floats,
    check_finite,
    feature_mismatch,
    per_step_array,
    read_meta,
    read_npz,
    stored_numbers,
)
from wayex.errors import DemoError, TaskError
from wayex.io import write_bytes_atomic

if TYPE_CHECKING:
    from wayex.tasks.base import TaskSpec

FORMAT_VERSION = 1
_REQUIRED_KEYS = ("states", "lengths", "placements", "seeds", "successes", "meta")


def _registered_spec(task_id: str) -> TaskSpec | None:
    """The spec of a registered task, or None for an id no family knows (a user's own env)."""
    from wayex.tasks import get_task  # late: the registry imports every simulator family's module

    try:
        return get_task(task_id).spec
    except TaskError:
        return None


@dataclass(frozen=True, kw_only=True)
class Demonstration:
    """One demonstration: states s*_0..s*_T of relative features, with provenance.

    >>> import numpy as np
    >>> demo = Demonstration(states=np.zeros((3, 2)), feature_names=("a", "b"), task_id="toy")
    >>> demo.num_states, demo.num_features
    (3, 2)
    """

    states: np.ndarray
    """(T + 1, K) float64: the waypoints."""
    feature_names: tuple[str, ...]
    """K names, one per column of ``states``."""
    task_id: str
    """The task the demo belongs to."""
    placement: np.ndarray | None = None
    """The start/goal placement vector of the demo's episode (None: unknown)."""
    actions: np.ndarray | None = None
    """(T, A), optional: for baselines that need actions. WayEx never reads them."""
    observations: np.ndarray | None = None
    """(T + 1, O), optional raw env observations."""
    simulator_states: np.ndarray | None = None
    """(T + 1, S), optional: the simulator's full state at each step (Meta-World), from which
    ``--demo-starts`` starts training episodes. WayEx's waypoints never read them."""
    seed: int | None = None
    """Seed of the recorded episode."""
    source: str = "unknown"
    """Who made it (``metaworld-scripted-policy``, ``user``, ...)."""
    success: bool = True
    """Whether the demo reached the goal."""

    def __post_init__(self) -> None:
        where = f"demonstration of {self.task_id!r}"
        states = as_floats("states", self.states, where)
        if states.ndim != 2:
            raise DemoError(f"{where}: states must have shape (T+1, K), got rank {states.ndim} with shape {states.shape}")
        if states.shape[0] < 2:
            raise DemoError(f"{where}: a demonstration needs at least 2 states (start and goal), got {states.shape[0]}")
        if len(self.feature_names) != states.shape[1]:
            raise DemoError(f"{where}: {states.shape[1]} feature columns but {len(self.feature_names)} feature names")
        check_finite("states", states, where)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "feature_names", tuple(self.feature_names))
        if self.placement is not None:
            placement = as_floats("placement", self.placement, where).reshape(-1)
            check_finite("placement", placement, where)
            object.__setattr__(self, "placement", placement)
        steps = states.shape[0]
        for name, rows, shape in (("actions", steps - 1, f"(T={steps - 1}, A)"),
                                  ("observations", steps, f"(T+1={steps}, O)"),
                                  ("simulator_states", steps, f"(T+1={steps}, S)")):
            object.__setattr__(self, name, per_step_array(name, getattr(self, name), rows=rows, shape=shape, where=where))

    @classmethod
    def from_states(
        cls,
        states: np.ndarray,
        *,
        task: str,
        placement: np.ndarray | None = None,
        actions: np.ndarray | None = None,
        seed: int | None = None,
        source: str = "user",
        feature_names: Sequence[str] | None = None,
    ) -> Demonstration:
        """A demonstration from a user's own array of relative feature states.

        The checks are those :func:`load_demos` makes on a file, so an array that passes here also
        survives a save and load. For a registered task the width, feature names and placement
        length are the task's; an unregistered id (a user's own env) is taken as given.

        >>> import numpy as np
        >>> demo = Demonstration.from_states(np.zeros((3, 7)), task="door-open")
        >>> demo.num_states, demo.feature_names[0], demo.source
        (3, 'hand_minus_handle_x', 'user')
        >>> Demonstration.from_states(np.zeros((3, 2)), task="door-open")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        wayex.errors.DemoError: task 'door-open' has 7 features (hand_minus_handle_x, ...), the states have 2 columns: ...

        :param states: (T + 1, K) relative features, T >= 1, all finite.
        :param task: the task they belong to (``wayex tasks``).
        :param placement: the episode's start/goal placement vector, if known (training from the
            demo's start/goal needs it).
        :param actions: (T, A) actions, if known (only the baselines read them).
        :param seed: the seed of the episode, if known (an int >= 0).
        :param source: provenance label.
        :param feature_names: K names, for an unregistered task only (default ``f0..fK-1``); a
            registered task's names are its own.
        :raises DemoError: saying what does not fit and how to fix it.
        """
        where = f"states for task {task!r}"
        try:
            array = np.asarray(states, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise DemoError(f"{where}: states must be a numeric array of shape (T+1, K): {exc}") from None
        if array.ndim != 2:
            raise DemoError(f"{where}: states must have shape (T+1, K), got rank {array.ndim} with shape {array.shape}")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise DemoError(f"{where}: seed must be an int >= 0 or None, got {seed!r}")
        spec = _registered_spec(task)
        if spec is not None:
            if array.shape[1] != spec.num_features:
                raise DemoError(
                    f"task {task!r} has {spec.num_features} features ({', '.join(spec.feature_names)}), "
                    f"the states have {array.shape[1]} columns: give one column per feature, in that order"
                )
            if feature_names is not None and tuple(feature_names) != spec.feature_names:
                raise DemoError(f"task {task!r} names its features {', '.join(spec.feature_names)}; leave feature_names out")
            names = spec.feature_names
            if placement is not None and np.size(placement) != len(spec.placement_names):
                raise DemoError(
                    f"task {task!r} has a placement of {len(spec.placement_names)} entries "
                    f"({', '.join(spec.placement_names)}), got {np.size(placement)}"
                )
        else:
            names = tuple(feature_names) if feature_names is not None else tuple(f"f{i}" for i in range(array.shape[1]))
        return cls(
            states=array,
            feature_names=names,
            task_id=task,
            placement=placement,
            actions=actions,
            seed=None if seed is None else int(seed),
            source=source,
        )

    @property
    def num_states(self) -> int:
        """T + 1."""
        return int(self.states.shape[0])

    @property
    def num_features(self) -> int:
        """K."""
        return int(self.states.shape[1])

    def check_task(self, task_id: str, feature_names: Sequence[str]) -> None:
        """Raise :class:`DemoError` unless the demo fits the task.

        :param task_id: the task about to use it.
        :param feature_names: that task's feature names: the demo's columns must carry them, in order.
        :raises DemoError: for another task, or other feature names (another count, or the same
            count under other names).
        """
        if self.task_id != task_id:
            raise DemoError(f"the demonstration is of task {self.task_id!r}, not {task_id!r}: record one with `wayex demo record {task_id}`")
        problem = feature_mismatch(f"demonstration of {task_id!r}", task_id, self.feature_names, feature_names)
        if problem is not None:
            raise DemoError(problem)


def check_demo_destination(path: str | Path) -> None:
    """Refuse a destination a demonstration file cannot be written to, before anything is recorded.

    :param path: where a demonstration file is to go.
    :raises DemoError: if ``path`` is a folder, or a folder above it is a file.
    """
    target = Path(path)
    if target.is_dir():
        raise DemoError(
            f"{str(target)!r} is a folder, not a file: give the demonstration file's own path (--out), "
            f"such as {str(target / 'demo.npz')!r}"
        )
    for parent in target.parents:
        if parent.exists():
            if not parent.is_dir():
                raise DemoError(f"cannot write {str(target)!r}: {str(parent)!r} is a file, not a folder; choose another path")
            break


def save_demos(path: str | Path, demos: Sequence[Demonstration]) -> None:
    """Write demonstrations of one task to ``path`` (.npz), atomically.

    :param path: destination; an existing file is replaced only once the new one is complete.
    :param demos: one or more demonstrations of the same task and features.
    :raises DemoError: for no demos, demos of different tasks or features, or a ``path`` that is a folder.
    """
    if not demos:
        raise DemoError("nothing to save: no demonstrations")
    check_demo_destination(path)
    first = demos[0]
    for demo in demos[1:]:
        if demo.task_id != first.task_id or demo.feature_names != first.feature_names:
            raise DemoError("all demonstrations in one file must share task and feature names")
    has_actions = all(d.actions is not None for d in demos)
    has_obs = all(d.observations is not None for d in demos)
    has_placement = all(d.placement is not None for d in demos)
    has_simulator_states = all(d.simulator_states is not None for d in demos) and len({d.simulator_states.shape[1] for d in demos}) == 1  # type: ignore[union-attr]
    arrays: dict[str, np.ndarray] = {
        "states": np.concatenate([d.states for d in demos]),
        "lengths": np.array([d.num_states for d in demos], dtype=np.int64),
        "placements": np.stack([d.placement for d in demos]) if has_placement else np.zeros((len(demos), 0)),
        "seeds": np.array([-1 if d.seed is None else d.seed for d in demos], dtype=np.int64),
        "successes": np.array([d.success for d in demos], dtype=bool),
        "meta": np.array(
            json.dumps(
                {
                    "format_version": FORMAT_VERSION,
                    "task_id": first.task_id,
                    "feature_names": list(first.feature_names),
                    "sources": [d.source for d in demos],
                }
            )
        ),
    }
    if has_actions:
        arrays["actions"] = np.concatenate([d.actions for d in demos])  # type: ignore[misc]
    if has_obs:
        arrays["observations"] = np.concatenate([d.observations for d in demos])  # type: ignore[misc]
    if has_simulator_states:
        arrays["simulator_states"] = np.concatenate([d.simulator_states for d in demos])  # type: ignore[misc]
    write_bytes_atomic(path, lambda handle: np.savez_compressed(handle, **arrays))


def load_demos(path: str | Path, *, task_id: str | None = None, feature_names: Sequence[str] | None = None) -> list[Demonstration]:
    """Read and validate every demonstration in a file.

    :param path: a file written by :func:`save_demos` (``wayex demo record``).
    :param task_id: if given, the demos must belong to this task.
    :param feature_names: if given, the demos' feature columns must carry these names, in this
        order (the task's ``feature_names``).
    :raises DemoError: with a message saying what is wrong and how to fix it.
    """
    file = Path(path)
    if not file.exists():
        raise DemoError(f"demonstration file {str(file)!r} does not exist; record one with `wayex demo record TASK --out {file}`")
    if file.is_dir():
        raise DemoError(f"{str(file)!r} is a folder, not a demonstration file (.npz)")
    contents = read_npz(file)
    missing = [key for key in _REQUIRED_KEYS if key not in contents]
    if missing:
        raise DemoError(f"{str(file)!r} lacks the keys {', '.join(missing)}: it was not written by `wayex demo record`")
    where = f"{str(file)!r}"
    file_task, names, sources = read_meta(contents["meta"], where)
    states = stored_numbers("states", contents["states"], where)
    lengths = stored_numbers("lengths", contents["lengths"], where, kinds="iu", what="whole numbers (states per demonstration)")
    if states.ndim != 2:
        raise DemoError(f"{where}: states must have shape (T+1, K), got rank {states.ndim} with shape {states.shape}")
    if lengths.ndim != 1 or lengths.size == 0 or np.any(lengths < 0) or int(lengths.sum()) != states.shape[0]:
        raise DemoError(f"{where}: demonstration lengths {lengths.tolist()} do not add up to the {states.shape[0]} stored states")
    if np.any(lengths < 2):
        raise DemoError(f"{where}: a demonstration needs at least 2 states, one has {int(lengths.min())}")
    states = states.astype(np.float64)
    check_finite("states", states, where)
    if len(names) != states.shape[1]:
        raise DemoError(f"{where}: {states.shape[1]} feature columns but {len(names)} feature names in its metadata")
    if task_id is not None and file_task != task_id:
        raise DemoError(f"{where} holds demonstrations of {file_task!r}, not {task_id!r}: record one with `wayex demo record {task_id}`")
    if feature_names is not None and states.shape[1] != len(feature_names):
        raise DemoError(
            f"{where}: task {file_task!r} has {len(feature_names)} features ({', '.join(feature_names)}), "
            f"the file's states have {states.shape[1]}: it was recorded with another feature set; record it again"
        )
    if feature_names is not None:
        problem = feature_mismatch(where, file_task, names, feature_names)
        if problem is not None:
            raise DemoError(problem)
    n = lengths.size
    placements = stored_numbers("placements", contents["placements"], where)
    seeds = stored_numbers("seeds", contents["seeds"], where, kinds="iu", what="whole numbers (-1: unknown)")
    successes = stored_numbers("successes", contents["successes"], where, kinds="biu", what="true/false flags")
    if placements.ndim != 2 or placements.shape[0] != n or seeds.shape != (n,) or successes.shape != (n,):
        raise DemoError(f"{where}: per-demonstration arrays do not all have {n} rows")
    if successes.dtype.kind != "b" and not np.all((successes == 0) | (successes == 1)):
        raise DemoError(f"{where}: successes must be true/false flags (0 or 1), got {successes.tolist()}")
    state_starts = np.concatenate([[0], np.cumsum(lengths)])
    action_starts = np.concatenate([[0], np.cumsum(lengths - 1)])
    actions, observations = contents.get("actions"), contents.get("observations")
    simulator_states = contents.get("simulator_states")
    for key, optional in (("actions", actions), ("observations", observations), ("simulator_states", simulator_states)):
        if optional is not None:
            stored_numbers(key, optional, where)
    if actions is not None and (actions.ndim != 2 or actions.shape[0] != int((lengths - 1).sum())):
        raise DemoError(f"{where}: actions of shape {actions.shape} do not match the demonstrations' lengths")
    for key, per_state in (("observations", observations), ("simulator_states", simulator_states)):
        if per_state is not None and (per_state.ndim != 2 or per_state.shape[0] != states.shape[0]):
            raise DemoError(f"{where}: {key.replace('_', ' ')} of shape {per_state.shape} do not match the {states.shape[0]} states")
    # each array is checked whole here, so that a message names the file (a Demonstration names its task only)
    for key, values in (("placements", placements), ("actions", actions), ("observations", observations),
                        ("simulator_states", simulator_states)):
        check_finite(key, None if values is None else values.astype(np.float64), where)
    demos = []
    for i in range(n):
        s, e = state_starts[i], state_starts[i + 1]
        demos.append(
            Demonstration(
                states=states[s:e],
                feature_names=names,
                task_id=file_task,
                placement=placements[i] if placements.shape[1] > 0 else None,
                actions=None if actions is None else actions[action_starts[i] : action_starts[i + 1]],
                observations=None if observations is None else observations[s:e],
                simulator_states=None if simulator_states is None else simulator_states[s:e],
                seed=None if seeds[i] < 0 else int(seeds[i]),
                source=sources[i] if i < len(sources) else "unknown",
                success=bool(successes[i]),
            )
        )
    return demos
