"""A branch of a run: a new run folder that goes on from another run's checkpoint with a few settings changed.

What a researcher does to ask "what if, from here, ...": the run's model, replay buffer,
thresholds, curricula and RNGs at its checkpoint are copied into a new folder, the settings of
:data:`~wayex.method_building.BRANCH_SETTINGS` may change, and the copy trains on with them. The
source run is only read. ``branch.json`` in the new folder says where it came from and what changed.

    wayex train --resume runs/door-open__wayex-bound__s1 --branch runs/door-s1-tau005 --tau 0.005 --steps 130000
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from wayex.errors import ConfigError, RunFolderError
from wayex.io import write_json_atomic, write_yaml_atomic
from wayex.method_building import BRANCH_SETTINGS
from wayex.training.checkpoint import CHECKPOINT_DIR, PARTIAL_PREFIX, PREVIOUS_DIR, copy_checkpoint, resume_checkpoint
from wayex.training.folder import CONFIG_FILE, PREVIOUS_PREFIX, SUMMARY_FILE, RunFolder, read_config
from wayex.training.learn import RunResult
from wayex.training.lock import LOCK_FILE
from wayex.training.settings import flatten, option, with_settings

BRANCH_FILE = "branch.json"
"""The source run, the step it was branched at and every changed setting (old and new value)."""

_NOT_COPIED = (LOCK_FILE, CONFIG_FILE, SUMMARY_FILE, CHECKPOINT_DIR, PREVIOUS_DIR, BRANCH_FILE)


def branch_run(
    source: str | Path, target: str | Path, *, changes: Mapping[str, Any], steps: int | None = None,
    progress: bool | None = None, keep_checkpoint: bool | None = None,
) -> RunResult:
    """Train a new run in ``target`` from the checkpoint of the run in ``source``, with ``changes``.

    Everything is checked before ``target`` is made: the source holds a whole checkpoint, no
    other process trains into it, ``changes`` names only settings of
    :data:`~wayex.method_building.BRANCH_SETTINGS`, the new budget lies beyond the checkpoint and
    ``target`` is new (or empty). The new folder is written whole (its ``config.yaml`` last) or
    removed; once it is, it is a run folder like any other, which ``--resume`` continues.

    :param source: the run folder to branch from (read only).
    :param target: the new run folder.
    :param changes: new values of branch settings, by their flat names (``{"tau": 0.005}``).
    :param steps: the branch's budget in env steps (None: the source's).
    :param progress: show the progress bar (None: as the source's config says).
    :param keep_checkpoint: keep a checkpoint when the branch finishes (None: as the source's config says).
    :raises ConfigError: for a setting a branch may not change, or a value it refuses.
    :raises RunFolderError: if the source has no checkpoint or is training, or ``target`` holds anything.
    :raises RunFileError: if the source's checkpoint is damaged or its config.yaml changed since.
    """
    from wayex.training.run import _attempt, _disk_trouble, _refuse_changed_settings, _refuse_without_demo, _settings

    source, target = Path(source), Path(target)
    refused = sorted(set(changes) - set(BRANCH_SETTINGS))
    if refused:
        raise ConfigError(
            f"a branch goes on with the source run's networks, replay buffer and waypoints, so it may change only "
            f"{', '.join(option(name) for name in BRANCH_SETTINGS)} (and --steps, --progress, --keep-checkpoint); "
            f"{', '.join(option(name) for name in refused)} need{'s' if len(refused) == 1 else ''} a new run"
        )
    if target.resolve() == source.resolve():
        raise RunFolderError(f"--branch {str(target)!r} is the source run's own folder: give a new folder")
    with _disk_trouble(target), RunFolder.open(source) as held:  # no run trains into the source while it is copied
        config = read_config(held.path)
        checkpoint = resume_checkpoint(held.path)
        if checkpoint is None:
            raise RunFolderError(
                f"{str(source)!r} has no checkpoint to branch from: a run keeps one while it trains or is interrupted, "
                "and once it has finished only if trained with --keep-checkpoint"
            )
        _refuse_without_demo(held.path)
        _refuse_changed_settings(held.path, config, checkpoint)
        # the options a resume may change, as a resume changes them
        branched, _ = _settings(with_settings(config, out=str(target), **dict(changes)), progress=progress, steps=steps,
                                keep_checkpoint=keep_checkpoint)
        if branched.steps <= checkpoint.timesteps:
            raise ConfigError(
                f"{str(source)!r}'s checkpoint is of step {checkpoint.timesteps} and the branch's budget is "
                f"{branched.steps}: give --steps above {checkpoint.timesteps}"
            )
        before, after = flatten(config), flatten(branched)
        changed = {name: [before[name], after[name]] for name in BRANCH_SETTINGS if before[name] != after[name]}
        folder = RunFolder.claim(target)  # refuses a folder that holds anything, before it is touched
        try:
            _copy_run(held.path, folder.path)
            copy_checkpoint(checkpoint, folder.path, config=branched.to_dict())
            write_json_atomic(folder.path / BRANCH_FILE, {
                "source": str(held.path.resolve()), "from_step": checkpoint.timesteps, "changed": changed,
            })
            write_yaml_atomic(folder.path / CONFIG_FILE, branched.to_dict())  # last: from here it is a run folder
        except BaseException:
            folder.discard()
            raise
    with _disk_trouble(target), folder:
        new_checkpoint = resume_checkpoint(folder.path)
        assert new_checkpoint is not None  # copied whole above
        return _attempt(branched, folder, start="resume", checkpoint=new_checkpoint, own_demos=True, write_config=False)


def _copy_run(source: Path, target: Path) -> None:
    """Copy a run folder's files but its lock, config, summary, checkpoints and earlier attempts.

    :param source: the source run folder.
    :param target: the branch's folder.
    """
    for entry in sorted(source.iterdir()):
        name = entry.name
        if name in _NOT_COPIED or name.startswith((PARTIAL_PREFIX, PREVIOUS_PREFIX)) or entry.is_symlink():
            continue
        if entry.is_dir():
            shutil.copytree(entry, target / name)
        else:
            shutil.copy2(entry, target / name)


def read_branch(run_dir: str | Path) -> dict[str, Any] | None:
    """A run folder's ``branch.json`` (source, from_step, changed), or None for a run trained from step 0.

    :param run_dir: a run folder.
    """
    path = Path(run_dir) / BRANCH_FILE
    return json.loads(path.read_text()) if path.is_file() else None
