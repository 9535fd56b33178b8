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
"""

from __future__ import annotations

import json
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wayex.errors import DemoError, TaskError
from wayex.io import write_bytes_atomic

if TYPE_CHECKING:
    from wayex.tasks.base import TaskSpec

FORMAT_VERSION = 1
_REQUIRED_KEYS = ("states", "lengths", "placements", "seeds", "successes", "meta")
MAX_MAGNITUDE = 1e6
"""The largest absolute value a demonstration's arrays may hold. They are metres, radians, actions
in [-1, 1] and simulator positions and velocities: a value beyond this is a corrupt or mis-scaled
array, which would otherwise pass as a demo and swamp every waypoint distance."""
_HOW_TO_MAKE_ONE = (
    "make one with `wayex demo record TASK --out FILE`, or from your own states with "
    "`Demonstration.from_states` and `save_demos` (README, \"Demonstrations from elsewhere\")"
)


def _registered_spec(task_id: str) -> TaskSpec | None:
    """The spec of a registered task, or None for an id no family knows (a user's own env)."""
    from wayex.tasks import get_task  # late: the registry imports every simulator family's module

    try:
        return get_task(task_id).spec
    except TaskError:
        return None


def _check_finite(name: str, array: np.ndarray | None, where: str) -> None:
    """Refuse an array that holds NaN, inf, or a value beyond :data:`MAX_MAGNITUDE`.

    :param name: what the array is, for the message (``states``, ``placement``, ...).
    :param array: a float array, or None (nothing to check).
    :param where: the demonstration or file, for the message.
    :raises DemoError: naming the array and the first row at fault.
    """
    if array is None:
        return
    if not np.all(np.isfinite(array)):
        bad = int(np.argwhere(~np.isfinite(array))[0][0])
        raise DemoError(f"{where}: {name} contain NaN or inf (first at row {bad}); re-record or clean the demonstration")
    too_large = np.abs(array) > MAX_MAGNITUDE
    if np.any(too_large):
        at = tuple(int(i) for i in np.argwhere(too_large)[0])
        raise DemoError(
            f"{where}: {name} hold {float(array[at]):g} (first at row {at[0]}), beyond the +-{MAX_MAGNITUDE:g} that "
            "a demonstration's values stay within: the array is corrupt or mis-scaled; re-record or clean the demonstration"
        )


def _feature_mismatch(where: str, task_id: str, have: Sequence[str], want: Sequence[str]) -> str | None:
    """Why a demonstration's feature columns do not fit a task's features, or None where they do.

    A demo with the right number of columns under other names is as wrong as one with another
    count: its columns were computed for another feature set (or renamed), and a run trained on it
    cannot be loaded back, since the run's own demo.npz no longer names the task's features.

    :param where: the demonstration or file, for the message.
    :param task_id: the task that is to use the demo.
    :param have: the demonstration's feature names.
    :param want: the task's feature names.
    """
    have, want = tuple(have), tuple(want)
    if len(have) != len(want):
        return (
            f"{where}: task {task_id!r} has {len(want)} features ({', '.join(want)}), the demonstration has "
            f"{len(have)}: it was recorded with another feature set; record it again with `wayex demo record {task_id}`"
        )
    if have != want:
        column = next(i for i, (a, b) in enumerate(zip(have, want, strict=True)) if a != b)
        return (
            f"{where}: feature column {column} is named {have[column]!r} where task {task_id!r} has "
            f"{want[column]!r} (its features, in order: {', '.join(want)}): the demonstration was recorded with "
            f"another feature set or its columns were renamed; record it again with `wayex demo record {task_id}`"
        )
    return None


def _as_floats(name: str, values: Any, where: str) -> np.ndarray:
    """``values`` as a float64 array.

    :param name: what they are, for the message.
    :param values: anything array-like.
    :param where: the demonstration, for the message.
    :raises DemoError: if they are not numbers (strings, ragged rows, objects).
    """
    try:
        return np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DemoError(f"{where}: {name} must be a numeric array: {exc}") from None


def _per_step_array(name: str, values: Any, *, rows: int, shape: str, where: str) -> np.ndarray | None:
    """``values`` as a finite float64 array of ``rows`` rows (one per step or state), or None if it is None.

    :raises DemoError: naming the expected ``shape`` where it is not 2-D with ``rows`` rows, or not finite.
    """
    if values is None:
        return None
    array = _as_floats(name, values, where)
    if array.ndim != 2 or array.shape[0] != rows:
        raise DemoError(f"{where}: {name} must have shape {shape}, got {array.shape}")
    _check_finite(name, array, where)
    return array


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
        states = _as_floats("states", self.states, where)
        if states.ndim != 2:
            raise DemoError(f"{where}: states must have shape (T+1, K), got rank {states.ndim} with shape {states.shape}")
        if states.shape[0] < 2:
            raise DemoError(f"{where}: a demonstration needs at least 2 states (start and goal), got {states.shape[0]}")
        if len(self.feature_names) != states.shape[1]:
            raise DemoError(f"{where}: {states.shape[1]} feature columns but {len(self.feature_names)} feature names")
        _check_finite("states", states, where)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "feature_names", tuple(self.feature_names))
        if self.placement is not None:
            placement = _as_floats("placement", self.placement, where).reshape(-1)
            _check_finite("placement", placement, where)
            object.__setattr__(self, "placement", placement)
        steps = states.shape[0]
        for name, rows, shape in (("actions", steps - 1, f"(T={steps - 1}, A)"),
                                  ("observations", steps, f"(T+1={steps}, O)"),
                                  ("simulator_states", steps, f"(T+1={steps}, S)")):
            object.__setattr__(self, name, _per_step_array(name, getattr(self, name), rows=rows, shape=shape, where=where))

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
        problem = _feature_mismatch(f"demonstration of {task_id!r}", task_id, self.feature_names, feature_names)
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


def _read_npz(file: Path) -> dict[str, np.ndarray]:
    """Every array of a .npz file, without running any pickled code.

    :param file: an existing file.
    :raises DemoError: if it is not a .npz archive of plain arrays, or is damaged.
    """
    not_a_demo = f"{str(file)!r} is not a wayex demonstration file (.npz)"
    damaged = f"{str(file)!r} is damaged (an .npz archive cut short or overwritten)"
    again = "record it again, or copy it again from where it came from"
    # the handle is ours, so that it is closed on every way out (np.load leaves its own open when the zip is bad)
    with open(file, "rb") as handle:
        try:
            loaded = np.load(handle, allow_pickle=False)
        except (zipfile.BadZipFile, ValueError, OSError, EOFError):
            handle.seek(0)
            if handle.read(4) == b"PK\x03\x04":  # a zip archive's first bytes: an .npz, broken
                raise DemoError(f"{damaged}; {again}") from None
            # numpy's own message speaks of allow_pickle, which is no way to get a demo
            raise DemoError(f"{not_a_demo} (it is not a NumPy .npz archive): {_HOW_TO_MAKE_ONE}") from None
        if not isinstance(loaded, np.lib.npyio.NpzFile):
            raise DemoError(f"{not_a_demo} (it holds a single NumPy array, as a .npy file does): {_HOW_TO_MAKE_ONE}")
        contents: dict[str, np.ndarray] = {}
        with loaded as data:
            for key in data.files:
                try:
                    contents[key] = data[key]
                except ValueError:
                    raise DemoError(
                        f"{not_a_demo}: its array {key!r} holds Python objects, which a demo never does: {_HOW_TO_MAKE_ONE}"
                    ) from None
                except (zipfile.BadZipFile, zlib.error, OSError, EOFError) as exc:
                    raise DemoError(f"{damaged}: its array {key!r} cannot be read ({exc}); {again}") from None
    return contents


def _numbers(name: str, array: np.ndarray, where: str, *, kinds: str = "iuf", what: str = "numbers") -> np.ndarray:
    """``array`` if its dtype is one of ``kinds`` (numpy's dtype kinds), refused otherwise.

    :param name: the array's key in the file, for the message.
    :param array: the array as stored.
    :param where: the file, for the message.
    :param kinds: the dtype kinds accepted (``iuf``: integers and floats; ``iu``: integers only).
    :param what: what the array must hold, for the message.
    :raises DemoError: naming the array and the dtype it has.
    """
    if array.dtype.kind not in kinds:
        raise DemoError(
            f"{where}: {name} must hold {what}, but the file stores them as {array.dtype} "
            f"(e.g. {array.reshape(-1)[:1].tolist()}): it was not written by `wayex demo record`; {_HOW_TO_MAKE_ONE}"
        )
    return array


def _read_meta(raw: np.ndarray, where: str) -> tuple[str, tuple[str, ...], list[str]]:
    """The task id, feature names and per-demo sources of a file's ``meta`` entry.

    :param raw: the ``meta`` array (a 0-d string holding JSON).
    :param where: the file, for the message.
    :raises DemoError: if it is not the JSON :func:`save_demos` writes.
    """
    unreadable = f"{where}: unreadable metadata"
    try:
        meta = json.loads(str(raw))
    except ValueError as exc:
        raise DemoError(f"{unreadable} (not JSON: {exc}); it was not written by `wayex demo record`") from None
    if not isinstance(meta, dict):
        raise DemoError(f"{unreadable} (a JSON {type(meta).__name__}, not an object); it was not written by `wayex demo record`")
    task, names, sources = meta.get("task_id"), meta.get("feature_names"), meta.get("sources") or []
    if not isinstance(task, str) or not task:
        raise DemoError(f"{unreadable}: task_id must be a task id string, got {task!r}")
    if not isinstance(names, list) or not all(isinstance(name, str) for name in names):
        raise DemoError(f"{unreadable}: feature_names must be a list of strings, got {names!r}")
    if not isinstance(sources, list) or not all(isinstance(source, str) for source in sources):
        raise DemoError(f"{unreadable}: sources must be a list of strings, got {sources!r}")
    return task, tuple(names), sources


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
    contents = _read_npz(file)
    missing = [key for key in _REQUIRED_KEYS if key not in contents]
    if missing:
        raise DemoError(f"{str(file)!r} lacks the keys {', '.join(missing)}: it was not written by `wayex demo record`")
    where = f"{str(file)!r}"
    file_task, names, sources = _read_meta(contents["meta"], where)
    states = _numbers("states", contents["states"], where)
    lengths = _numbers("lengths", contents["lengths"], where, kinds="iu", what="whole numbers (states per demonstration)")
    if states.ndim != 2:
        raise DemoError(f"{where}: states must have shape (T+1, K), got rank {states.ndim} with shape {states.shape}")
    if lengths.ndim != 1 or lengths.size == 0 or np.any(lengths < 0) or int(lengths.sum()) != states.shape[0]:
        raise DemoError(f"{where}: demonstration lengths {lengths.tolist()} do not add up to the {states.shape[0]} stored states")
    if np.any(lengths < 2):
        raise DemoError(f"{where}: a demonstration needs at least 2 states, one has {int(lengths.min())}")
    states = states.astype(np.float64)
    _check_finite("states", states, where)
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
        problem = _feature_mismatch(where, file_task, names, feature_names)
        if problem is not None:
            raise DemoError(problem)
    n = lengths.size
    placements = _numbers("placements", contents["placements"], where)
    seeds = _numbers("seeds", contents["seeds"], where, kinds="iu", what="whole numbers (-1: unknown)")
    successes = _numbers("successes", contents["successes"], where, kinds="biu", what="true/false flags")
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
            _numbers(key, optional, where)
    if actions is not None and (actions.ndim != 2 or actions.shape[0] != int((lengths - 1).sum())):
        raise DemoError(f"{where}: actions of shape {actions.shape} do not match the demonstrations' lengths")
    for key, per_state in (("observations", observations), ("simulator_states", simulator_states)):
        if per_state is not None and (per_state.ndim != 2 or per_state.shape[0] != states.shape[0]):
            raise DemoError(f"{where}: {key.replace('_', ' ')} of shape {per_state.shape} do not match the {states.shape[0]} states")
    # each array is checked whole here, so that a message names the file (a Demonstration names its task only)
    for key, values in (("placements", placements), ("actions", actions), ("observations", observations),
                        ("simulator_states", simulator_states)):
        _check_finite(key, None if values is None else values.astype(np.float64), where)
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
