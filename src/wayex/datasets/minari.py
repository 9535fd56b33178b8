"""Import demonstrations from, and export them to, local `Minari <https://minari.farama.org>`_ datasets.

A Minari episode holds T + 1 observations and T actions, rewards, terminations and truncations.
wayex writes each demonstration as one episode in wayex's own convention: reward -1 per step and
0 on a successful last step, which terminates; an episode that did not succeed ends in a
truncation. ``infos["features"]`` holds the demo's states and ``infos["is_success"]`` the success
flag of each state, and ``infos["simulator_state"]`` the simulator states where the demo has them
(``--demo-starts``). What Minari has no place for (task id, feature names, each demo's placement,
seed and source) goes in the dataset's metadata under the key ``"wayex"``, as JSON, whose floats
round-trip exactly, so an export followed by an import gives back the same demonstrations.

A dataset that wayex did not write has no such metadata: :func:`import_minari` then computes the
features from the observations with the named task's feature function
(:mod:`wayex.datasets.minari_foreign`).

Datasets live under ``MINARI_DATASETS_PATH`` (default ``~/.minari/datasets``); nothing is
downloaded.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np

from wayex.datasets.minari_foreign import SUCCESS_INFO_KEYS, foreign_demos
from wayex.demo import Demonstration
from wayex.errors import DemoError, WayexError

METADATA_KEY = "wayex"
"""The key of the dataset metadata entry that wayex writes on export."""
FORMAT_VERSION = 1


def _minari() -> ModuleType:
    """The minari package, or a :class:`WayexError` that says how to install it."""
    try:
        import h5py  # noqa: F401  (minari's default storage; minari itself imports it only when reading)
        import minari
    except ImportError as exc:
        raise WayexError(f"Minari datasets need the minari and h5py packages ({exc}): pip install wayex[minari]") from None
    return minari


def _datasets_root(minari: ModuleType) -> Path:
    return Path(minari.storage.get_dataset_path())


def _where_datasets_live(minari: ModuleType) -> str:
    setting = os.environ.get("MINARI_DATASETS_PATH")
    if setting:
        return f"MINARI_DATASETS_PATH is {setting}"
    return f"MINARI_DATASETS_PATH is unset, so Minari looks in {_datasets_root(minari)}"


@contextlib.contextmanager
def _datasets_path(path: Path) -> Iterator[None]:
    """Point Minari at another datasets folder for the duration (it reads the variable on every call)."""
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    try:
        yield
    finally:
        if before is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def _check_dataset_id(dataset_id: str) -> str | None:
    """The id's namespace; a malformed id is a :class:`DemoError`."""
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        namespace, _, _ = parse_dataset_id(dataset_id)
    except (ValueError, TypeError):
        raise DemoError(
            f"{dataset_id!r} is not a Minari dataset id: use (namespace/)name-v<version>, e.g. wayex/door-open-v0"
        ) from None
    return namespace


def _episode_buffer(minari: ModuleType, demo: Demonstration) -> Any:
    steps = demo.num_states - 1
    rewards = np.full(steps, -1.0)
    if demo.success:
        rewards[-1] = 0.0
    last = np.zeros(steps, dtype=bool)
    last[-1] = True
    is_success = np.zeros(demo.num_states, dtype=bool)
    is_success[-1] = demo.success
    return minari.data_collector.EpisodeBuffer(
        seed=demo.seed,
        observations=demo.observations,
        actions=demo.actions,
        rewards=rewards.tolist(),
        terminations=(last & demo.success).tolist(),
        truncations=(last & (not demo.success)).tolist(),
        infos={"features": demo.states, "is_success": is_success}
        | ({} if demo.simulator_states is None else {"simulator_state": demo.simulator_states}),
    )


def _box_for(width: int, given: gym.spaces.Space | None, what: str) -> gym.spaces.Box:
    if given is None:
        # The demo file does not know the env's bounds; float64 keeps the stored values exact.
        return gym.spaces.Box(-np.inf, np.inf, shape=(width,), dtype=np.float64)
    if not isinstance(given, gym.spaces.Box) or given.shape != (width,):
        raise DemoError(f"the {what} space must be a Box of shape ({width},), like the demonstrations' {what}s; got {given}")
    return given


def export_minari(
    demos: Sequence[Demonstration],
    dataset_id: str,
    *,
    author: str = "wayex",
    author_email: str | None = None,
    code_permalink: str | None = None,
    description: str | None = None,
    observation_space: gym.spaces.Box | None = None,
    action_space: gym.spaces.Box | None = None,
) -> Path:
    """Write demonstrations of one task as a new local Minari dataset.

    The dataset appears complete or not at all: it is built in a hidden folder beside the
    datasets and renamed into place at the end.

    :param demos: demonstrations of one task and feature set, each with observations and actions
        (``wayex demo record`` stores both; a states-only demo has nothing for Minari's per-step
        data).
    :param dataset_id: ``(namespace/)name-v<version>``; it must not exist yet.
    :param author: the dataset's author (Minari metadata).
    :param author_email: the author's contact (Minari metadata), if any.
    :param code_permalink: a link to the code that produced the demos (Minari metadata), if any.
    :param description: Minari's description (default: one naming the task, count and sources).
    :param observation_space: a Box of the observations' width (default: unbounded float64).
    :param action_space: a Box of the actions' width (default: unbounded float64).
    :return: the dataset's folder.
    :raises DemoError: for demos that cannot be exported, a bad id or an existing dataset.
    """
    minari = _minari()
    if not demos:
        raise DemoError("nothing to export: no demonstrations")
    first = demos[0]
    widths: set[tuple[int, int]] = set()
    for i, demo in enumerate(demos):
        if demo.task_id != first.task_id:
            raise DemoError(f"demonstration {i} is of {demo.task_id!r}, demonstration 0 of {first.task_id!r}: one dataset holds one task")
        if demo.feature_names != first.feature_names:
            raise DemoError(f"demonstration {i} has other features than demonstration 0: one dataset holds one feature set")
        if demo.observations is None or demo.actions is None:
            missing = " or ".join(name for name in ("observations", "actions") if getattr(demo, name) is None)
            raise DemoError(
                f"demonstration {i} of {demo.task_id!r} has no {missing}: a Minari dataset stores the observations and "
                f"actions of every step; export demos recorded with `wayex demo record {demo.task_id}`"
            )
        widths.add((demo.observations.shape[1], demo.actions.shape[1]))
    if len(widths) > 1:
        raise DemoError(f"the demonstrations' (observation, action) widths differ: {sorted(widths)}; one dataset has one of each")
    ((obs_width, act_width),) = widths
    obs_space = _box_for(obs_width, observation_space, "observation")
    act_space = _box_for(act_width, action_space, "action")
    namespace = _check_dataset_id(dataset_id)
    root = _datasets_root(minari)
    target = root / dataset_id
    if target.exists():
        raise DemoError(
            f"Minari dataset {dataset_id!r} already exists at {target}: choose another id or version, or delete it"
        )

    algorithm = ", ".join(sorted({d.source for d in demos}))
    wayex_meta = {
        "format_version": FORMAT_VERSION,
        "task_id": first.task_id,
        "feature_names": list(first.feature_names),
        "episodes": [
            {
                "placement": None if d.placement is None else d.placement.tolist(),
                "seed": d.seed,
                "source": d.source,
                "success": d.success,
            }
            for d in demos
        ],
    }
    buffers = [_episode_buffer(minari, d) for d in demos]
    if namespace is not None and namespace not in minari.namespace.list_local_namespaces():
        minari.namespace.create_namespace(namespace)
    staging = Path(tempfile.mkdtemp(prefix=".wayex-export-", dir=root))  # hidden: Minari's listings skip it
    try:
        with _datasets_path(staging), warnings.catch_warnings():
            # Minari warns for every optional field left None (eval env, env spec, e-mail, ...).
            warnings.filterwarnings("ignore", category=UserWarning, module=r"minari(\.|$)")
            dataset = minari.create_dataset_from_buffers(
                dataset_id=dataset_id,
                buffer=buffers,
                algorithm_name=algorithm,
                author=author,
                author_email=author_email,
                code_permalink=code_permalink,
                action_space=act_space,
                observation_space=obs_space,
                description=description or f"{len(demos)} wayex demonstration(s) of {first.task_id} ({algorithm})",
                data_format="hdf5",
            )
            dataset.storage.update_metadata({METADATA_KEY: wayex_meta})
        target.parent.mkdir(parents=True, exist_ok=True)
        os.rename(staging / dataset_id, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target


def _load(minari: ModuleType, dataset_id: str) -> Any:
    _check_dataset_id(dataset_id)
    path = _datasets_root(minari) / dataset_id
    if not (path / "data").is_dir():
        raise DemoError(
            f"no local Minari dataset {dataset_id!r} (looked for {path}; {_where_datasets_live(minari)}): "
            "set MINARI_DATASETS_PATH to the folder that holds it, or export one with `wayex demo export`"
        )
    try:
        return minari.load_dataset(dataset_id, download=False)
    except (ValueError, OSError, KeyError, AssertionError) as exc:
        raise DemoError(f"Minari dataset {dataset_id!r} at {path} cannot be read: {exc}") from None


def import_minari(
    dataset_id: str,
    *,
    task: str | None = None,
    episodes: int | None = None,
    successful_only: bool = True,
) -> list[Demonstration]:
    """Read demonstrations from a local Minari dataset (never downloads).

    A dataset that :func:`export_minari` wrote gives back exactly the demonstrations exported. Any
    other dataset needs ``task``: its observations must be the task env's flat observations, and
    the demo states are the task's features of them. Such an episode succeeded if a per-step info
    ``is_success`` or ``success`` says so (it is then cut at its first successful state, where
    wayex's own recordings end: Meta-World episodes run on past success) or, where the dataset
    has no such info, if it ends in a termination.

    :param dataset_id: the dataset's id under ``MINARI_DATASETS_PATH``.
    :param task: the task the observations belong to; needed for a dataset not written by wayex,
        checked against the one recorded otherwise.
    :param episodes: take only the first this many demonstrations (default: all).
    :param successful_only: drop the episodes that did not succeed.
    :raises DemoError: for a missing or unreadable dataset, observations that do not fit the task,
        or too few (successful) episodes.
    """
    minari = _minari()
    if episodes is not None and episodes < 1:
        raise DemoError(f"episodes must be >= 1, got {episodes}")
    dataset = _load(minari, dataset_id)
    meta = dataset.storage.metadata.get(METADATA_KEY)
    if meta is not None:
        demos = _wayex_demos(dataset, dataset_id, meta, task)
    elif task is None:
        raise DemoError(
            f"Minari dataset {dataset_id!r} was not written by wayex: name the task its observations belong to "
            "(task=..., `--task`) so that wayex can compute the features"
        )
    else:
        demos = foreign_demos(dataset, dataset_id, task)
    kept: list[Demonstration] = []
    seen = 0
    for demo in demos:  # lazily: with ``episodes`` set, a large dataset is read only as far as needed
        seen += 1
        if demo.success or not successful_only:
            kept.append(demo)
            if len(kept) == episodes:
                break
    if not kept:
        raise DemoError(
            f"Minari dataset {dataset_id!r}: none of its {seen} episodes succeeded (a termination at the end, or "
            f"an info {' or '.join(SUCCESS_INFO_KEYS)}); import failed episodes with successful_only=False (`--include-failed`)"
        )
    if episodes is not None and len(kept) < episodes:
        which = "successful " if successful_only else ""
        raise DemoError(f"Minari dataset {dataset_id!r} has {len(kept)} {which}episode(s), asked for {episodes}")
    return kept


def _wayex_demos(dataset: Any, dataset_id: str, meta: dict[str, Any], task: str | None) -> Iterator[Demonstration]:
    where = f"Minari dataset {dataset_id!r}"
    try:
        task_id, names, records = meta["task_id"], tuple(meta["feature_names"]), list(meta["episodes"])
    except (KeyError, TypeError) as exc:
        raise DemoError(f"{where}: unreadable wayex metadata ({exc}); export the demonstrations again") from None
    if task is not None and task != task_id:
        raise DemoError(f"{where} holds demonstrations of {task_id!r}, not {task!r}")
    if len(records) != dataset.total_episodes:
        raise DemoError(
            f"{where}: its wayex metadata lists {len(records)} episodes, the dataset holds {dataset.total_episodes}: "
            "it was changed after `wayex demo export`; export the demonstrations again"
        )
    return _wayex_episodes(dataset, where, task_id, names, records)


def _wayex_episodes(
    dataset: Any, where: str, task_id: str, names: tuple[str, ...], records: list[dict[str, Any]]
) -> Iterator[Demonstration]:
    for record, episode in zip(records, dataset.iterate_episodes(), strict=True):
        infos = episode.infos or {}
        if "features" not in infos:
            raise DemoError(f"{where}: episode {episode.id} has no features in its infos; export the demonstrations again")
        placement = record.get("placement")
        yield Demonstration(
            states=np.asarray(infos["features"], dtype=np.float64),
            feature_names=names,
            task_id=task_id,
            placement=None if placement is None else np.asarray(placement, dtype=np.float64),
            actions=np.asarray(episode.actions, dtype=np.float64),
            observations=np.asarray(episode.observations, dtype=np.float64),
            simulator_states=np.asarray(infos["simulator_state"], dtype=np.float64) if "simulator_state" in infos else None,
            seed=record.get("seed"),
            source=str(record.get("source", "unknown")),
            success=bool(record.get("success", True)),
        )
