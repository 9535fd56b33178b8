"""Resumable checkpoints of a training run: written whole or not at all, found again after a crash.

A checkpoint is the folder ``<run>/checkpoint/``:

=========================  ================================================================
``model.zip``              the SB3 model (weights, optimisers, entropy coefficient, counters)
``replay_buffer.pkl``      SB3's pickled replay buffer (demo transitions, waypoint values, MC returns)
``rewarder_state.npz``     the waypoint thresholds, miss and growth counters (WayEx only)
``curriculum_state.json``  sigma and the open episode window of Eq. 4 (with expansion on)
``state.pkl``              RNG states and the callbacks' rows and counters
``config.json``            the run's settings as it trained (a resume refuses a config.yaml changed since)
``manifest.json``          written last: the step count, every file's size and SHA-256
=========================  ================================================================

It is assembled in a temporary folder beside it and renamed into place; the previous complete
checkpoint is moved to ``checkpoint.old/`` first and removed once the new one is in place. A
folder whose manifest is missing, or whose files do not match the sizes the manifest lists, is
never loaded, and no complete checkpoint is deleted before a newer complete one is in place, so a
crash at any moment leaves the new checkpoint or the previous one to resume from (a crash between
the manifest and the rename leaves the new one as a complete partial folder, which
:func:`recover_partial` puts in place).

No crash leaves ``checkpoint/`` (or, without it, ``checkpoint.old/``) incomplete: one that is, or
whose files do not match the manifest's checksums, was damaged after it was written, and
:func:`resume_checkpoint` refuses it, naming what is wrong, before anything is changed.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wayex.errors import RunFileError
from wayex.io import write_bytes_atomic, writing
from wayex.training.rng import capture_rng, restore_rng

CHECKPOINT_DIR = "checkpoint"
PREVIOUS_DIR = "checkpoint.old"
PARTIAL_PREFIX = ".checkpoint.partial"
MANIFEST_FILE = "manifest.json"
MODEL_FILE = "model.zip"
BUFFER_FILE = "replay_buffer.pkl"
REWARDER_FILE = "rewarder_state.npz"
CURRICULUM_FILE = "curriculum_state.json"
STATE_FILE = "state.pkl"
CONFIG_COPY_FILE = "config.json"
"""The run's resolved config as the checkpoint's state was trained with (absent before resume compared it)."""
FORMAT_VERSION = 2
"""2: the manifest lists each file's SHA-256; a version-1 checkpoint (sizes only) is still read."""
_REQUIRED = (MODEL_FILE, BUFFER_FILE, STATE_FILE)


@dataclass(frozen=True)
class Checkpoint:
    """A complete checkpoint found in a run folder.

    :param path: its folder.
    :param timesteps: the env steps the model had taken when it was written.
    :param files: the files it holds (name -> size in bytes), from its manifest.
    """

    path: Path
    timesteps: int
    files: dict[str, int]

    def has(self, name: str) -> bool:
        """Whether the checkpoint holds ``name``.

        :param name: a file name such as :data:`REWARDER_FILE`.
        """
        return name in self.files

    def read_state(self) -> dict[str, Any]:
        """The pickled RNG and callback state (``state.pkl``)."""
        with open(self.path / STATE_FILE, "rb") as handle:
            return pickle.load(handle)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # some file systems do not open folders; the rename is still atomic
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_file(path: Path) -> str:
    """fsync a file; return its SHA-256 (read back as it is on disk)."""
    with open(path, "rb+") as handle:
        os.fsync(handle.fileno())
    return _sha256(path)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def write_checkpoint(
    run_dir: Path,
    *,
    model: Any,
    rewarder: Any | None,
    state: dict[str, Any],
    schedule: Any | None = None,
    json_files: dict[str, Any] | None = None,
) -> Path:
    """Write a complete checkpoint of a run into ``run_dir/checkpoint/``, replacing the previous one.

    Call it only where the model, its buffer and its step count agree (between two SB3 rollouts,
    see :class:`~wayex.training.callbacks.CheckpointCallback`).

    :param run_dir: the run folder.
    :param model: the SB3 model (an off-policy algorithm with a replay buffer).
    :param rewarder: the waypoint rewarder, or None for the methods without one.
    :param state: RNG and callback state, pickled into ``state.pkl``.
    :param schedule: the knowledge-expansion state, written as ``curriculum_state.json`` (None: none).
    :param json_files: more files of JSON data (name -> data), such as a curriculum's state file.
    :return: the checkpoint folder.
    """
    return _assemble(run_dir, lambda partial, final: _write_partial(
        partial, final, model=model, rewarder=rewarder, state=state, schedule=schedule, json_files=json_files))


def _assemble(run_dir: Path, fill: Callable[[Path, Path], None]) -> Path:
    """Fill a partial checkpoint folder with ``fill(partial, final)`` (its manifest last) and rename it into place.

    :param run_dir: the run folder.
    :param fill: writes every file into ``partial``; ``final`` is the name a failed write reports.
    :return: the checkpoint folder.
    """
    partial, final = run_dir / f"{PARTIAL_PREFIX}-{os.getpid()}", run_dir / CHECKPOINT_DIR
    with writing(final):
        if partial.exists():
            shutil.rmtree(partial)
        partial.mkdir(parents=True)
    try:
        fill(partial, final)
    except BaseException:
        # incomplete (a full disk, a second Ctrl-C): never loadable, and the previous checkpoint is untouched
        shutil.rmtree(partial, ignore_errors=True)
        raise
    with writing(final):
        return _install(partial, run_dir)


def _write_partial(
    partial: Path, final: Path, *, model: Any, rewarder: Any | None, state: dict[str, Any], schedule: Any | None,
    json_files: dict[str, Any] | None,
) -> None:
    """Write every file of a checkpoint into ``partial``, the manifest last; a failed write names the file in ``final``."""
    with writing(final / MODEL_FILE):
        model.save(partial / MODEL_FILE)
    with writing(final / BUFFER_FILE):
        model.save_replay_buffer(partial / BUFFER_FILE)
    if rewarder is not None:
        with writing(final / REWARDER_FILE), open(partial / REWARDER_FILE, "wb") as handle:
            np.savez(handle, **rewarder.state_dict())
    extra = dict(json_files or {})
    if schedule is not None:
        extra[CURRICULUM_FILE] = schedule.state_dict()
    for name, data in extra.items():
        with writing(final / name):
            (partial / name).write_text(json.dumps(data))
    with writing(final / STATE_FILE), open(partial / STATE_FILE, "wb") as handle:
        pickle.dump(state, handle, protocol=pickle.HIGHEST_PROTOCOL)
    _write_manifest(partial, final, timesteps=int(model.num_timesteps))


def _write_manifest(partial: Path, final: Path, *, timesteps: int) -> None:
    """Sync every file of ``partial`` and write its manifest, the last file of a complete checkpoint."""
    files, checksums = {}, {}
    for path in sorted(partial.iterdir()):
        with writing(final / path.name):
            checksums[path.name] = _fsync_file(path)
        files[path.name] = path.stat().st_size
    manifest = {"format": FORMAT_VERSION, "timesteps": timesteps, "files": files, "sha256": checksums}
    # the manifest is the last file written: a folder without it is incomplete
    with writing(final / MANIFEST_FILE):
        write_bytes_atomic(partial / MANIFEST_FILE, lambda handle: handle.write(json.dumps(manifest, indent=2).encode()))
    _fsync_dir(partial)


def _install(complete: Path, run_dir: Path) -> Path:
    """Rename a complete checkpoint folder to ``checkpoint/``, keeping a complete one loadable throughout.

    Whichever of ``checkpoint/`` and ``checkpoint.old/`` is the one :func:`find_checkpoint` loads
    stays on disk until ``complete`` has taken its place: only an incomplete folder, or one older
    than a complete ``checkpoint/``, is deleted before the rename.
    """
    final, previous = run_dir / CHECKPOINT_DIR, run_dir / PREVIOUS_DIR
    if final.exists():
        if _read_complete(final, checksums=False) is not None:
            if previous.exists():
                shutil.rmtree(previous)  # older than checkpoint/, which is complete
            os.replace(final, previous)  # from here until the next rename, checkpoint.old is the one to load
        else:
            shutil.rmtree(final)  # half-written or damaged: checkpoint.old (if any) is still the one to load
    os.replace(complete, final)
    _fsync_dir(run_dir)
    if previous.exists():
        shutil.rmtree(previous)
    return final


def copy_checkpoint(checkpoint: Checkpoint, run_dir: Path, *, config: dict[str, Any]) -> Path:
    """Write a copy of ``checkpoint`` as ``run_dir/checkpoint/``, its settings replaced by ``config``
    (a branch of a run, :func:`wayex.training.branch.branch_run`), whole or not at all.

    The files are copied into a partial folder, :data:`CONFIG_COPY_FILE` is written anew and the
    manifest last, with every file's size and SHA-256 as it now is; the folder is then renamed into
    place, as :func:`write_checkpoint` does.

    :param checkpoint: the checkpoint to copy (checked whole by :func:`resume_checkpoint`).
    :param run_dir: the run folder that receives it.
    :param config: the settings the copy is to be trained with (``TrainConfig.to_dict()``).
    :return: the new checkpoint folder.
    """
    def fill(partial: Path, final: Path) -> None:
        for name in checkpoint.files:
            if name not in (CONFIG_COPY_FILE, MANIFEST_FILE):
                with writing(final / name):
                    shutil.copy2(checkpoint.path / name, partial / name)
        with writing(final / CONFIG_COPY_FILE):
            (partial / CONFIG_COPY_FILE).write_text(json.dumps(config))
        _write_manifest(partial, final, timesteps=checkpoint.timesteps)

    return _assemble(run_dir, fill)


def checkpoint_problem(folder: Path, *, checksums: bool = True) -> str | None:
    """What keeps a checkpoint folder from being loaded, in words, or None where it is complete.

    :param folder: a checkpoint folder.
    :param checksums: also compare every file with its SHA-256 in the manifest (reads them all).
    """
    try:
        manifest = json.loads((folder / MANIFEST_FILE).read_text())
    except FileNotFoundError:
        return f"its {MANIFEST_FILE} is missing"
    except (OSError, ValueError) as error:
        return f"its {MANIFEST_FILE} cannot be read ({type(error).__name__})"
    try:
        version = int(manifest["format"])
        files = {str(k): int(v) for k, v in manifest["files"].items()}
        int(manifest["timesteps"])
        sums = {str(k): str(v) for k, v in manifest.get("sha256", {}).items()}
    except (ValueError, KeyError, TypeError, AttributeError):
        return f"its {MANIFEST_FILE} is not a wayex checkpoint manifest"
    if version not in (1, FORMAT_VERSION):
        return f"it is of checkpoint format {version}, which this wayex does not read (it reads {FORMAT_VERSION} and 1)"
    missing = [name for name in _REQUIRED if name not in files]
    if missing:
        return f"its {MANIFEST_FILE} lists no {', '.join(missing)}"
    for name, size in files.items():
        path = folder / name
        if not path.is_file():
            return f"its {name} is missing"
        if path.stat().st_size != size:
            return f"its {name} has {path.stat().st_size} bytes where the manifest says {size}"
    if version >= 2:
        unsummed = sorted(set(files) - set(sums))
        if unsummed:
            return f"its {MANIFEST_FILE} gives no SHA-256 for {', '.join(unsummed)}"
        for name in sorted(files) if checksums else ():
            if _sha256(folder / name) != sums[name]:
                return f"its {name} does not match its SHA-256 in the manifest (changed after it was written)"
    return None


def _read_complete(folder: Path, *, checksums: bool = True) -> Checkpoint | None:
    if checkpoint_problem(folder, checksums=checksums) is not None:
        return None
    manifest = json.loads((folder / MANIFEST_FILE).read_text())
    return Checkpoint(path=folder, timesteps=int(manifest["timesteps"]), files={str(k): int(v) for k, v in manifest["files"].items()})


def find_checkpoint(run_dir: str | Path, *, checksums: bool = True) -> Checkpoint | None:
    """The newest complete checkpoint of a run folder, or None where none is.

    ``checkpoint/`` is preferred; ``checkpoint.old/`` is used only when the new one is missing
    or incomplete. Half-written folders (``.checkpoint.partial-*``) are never read. A resume
    goes through :func:`resume_checkpoint`, which refuses a damaged one instead.

    :param run_dir: the run folder.
    :param checksums: compare the files with the manifest's SHA-256 too (else sizes only).
    """
    folder = Path(run_dir)
    for name in (CHECKPOINT_DIR, PREVIOUS_DIR):
        found = _read_complete(folder / name, checksums=checksums)
        if found is not None:
            return found
    return None


def resume_checkpoint(run_dir: str | Path) -> Checkpoint | None:
    """The checkpoint a resume continues from, checked whole; None where the run wrote none yet.

    ``checkpoint/`` (or, without it, ``checkpoint.old/``) that is incomplete or fails its
    checksums is an error, raised before anything in the folder is changed; the partial folders
    of a killed write are then settled (:func:`recover_partial`).

    :param run_dir: the run folder.
    :raises RunFileError: naming the damaged checkpoint and what is wrong with it.
    """
    folder = Path(run_dir)
    for name in (CHECKPOINT_DIR, PREVIOUS_DIR):
        if (folder / name).exists():
            problem = checkpoint_problem(folder / name)
            if problem is not None:
                raise RunFileError(
                    f"the checkpoint {str(folder / name)!r} is damaged: {problem}; nothing was changed. Put the file back, "
                    f"or start the run over with `wayex train --resume {folder} --restart` (its files are kept in "
                    f"{folder}/previous-<n>/)"
                )
            break  # checkpoint/ is complete: checkpoint.old/ is older, maybe half-deleted
    recover_partial(folder)
    return find_checkpoint(folder, checksums=False)  # checked above, or installed complete by recover_partial


def remove_checkpoints(run_dir: Path) -> None:
    """Delete every checkpoint folder of a run, complete or partial (a finished run needs none).

    :param run_dir: the run folder.
    """
    for path in run_dir.iterdir() if run_dir.is_dir() else ():
        if path.is_dir() and (path.name in (CHECKPOINT_DIR, PREVIOUS_DIR) or path.name.startswith(PARTIAL_PREFIX)):
            shutil.rmtree(path)


def recover_partial(run_dir: Path) -> None:
    """Settle the partial checkpoint folders a killed run left behind, before a resume.

    A partial folder whose manifest was written (the kill came before its rename) is the newest
    complete checkpoint: it is put in place as ``checkpoint/`` when it is newer than the one
    :func:`find_checkpoint` would load. Every other partial folder is deleted.

    :param run_dir: the run folder.
    """
    partials = [p for p in (run_dir.iterdir() if run_dir.is_dir() else ()) if p.is_dir() and p.name.startswith(PARTIAL_PREFIX)]
    complete = [(found.timesteps, found.path) for found in map(_read_complete, partials) if found is not None]
    newest = max(complete, default=None)
    current = find_checkpoint(run_dir, checksums=False)
    if newest is not None and (current is None or newest[0] > current.timesteps):
        _install(newest[1], run_dir)
    for path in partials:
        if path.exists():
            shutil.rmtree(path)


def save_components(
    run_dir: Path, *, model: Any, rewarder: Any | None, task_env: Any, parts: list[Any], config: dict[str, Any] | None = None,
) -> Path:
    """Write a checkpoint of a run and its stateful parts (:class:`~wayex.training.curricula.Stateful`).

    Each part's state goes into ``state.pkl`` under its ``state_key``, or into its ``state_file``.

    :param run_dir: the run folder.
    :param model: the SB3 model.
    :param rewarder: the waypoint rewarder, or None.
    :param task_env: the unwrapped training task env (its generators).
    :param parts: the run's stateful parts.
    :param config: the run's settings (``TrainConfig.to_dict()``), kept as :data:`CONFIG_COPY_FILE`.
    :return: the checkpoint folder.
    """
    state: dict[str, Any] = {"rng": capture_rng(task_env=task_env, model=model)}
    files: dict[str, Any] = {} if config is None else {CONFIG_COPY_FILE: config}
    for part in parts:
        if part.state_file is not None:
            files[part.state_file] = part.state_dict()
        else:
            state[part.state_key] = part.state_dict()
    return write_checkpoint(run_dir, model=model, rewarder=rewarder, state=state, json_files=files)


def load_components(checkpoint: Checkpoint, *, parts: list[Any], task_env: Any, model: Any) -> None:
    """Restore the parts :func:`save_components` saved, then the RNGs (last: nothing draws after them).

    A part the checkpoint holds no state of (one written before the part existed) stays as built.

    :param checkpoint: the checkpoint.
    :param parts: the run's stateful parts.
    :param task_env: the unwrapped training task env.
    :param model: the resumed SB3 model.
    """
    state = checkpoint.read_state()
    for part in parts:
        if part.state_file is not None:
            if checkpoint.has(part.state_file):
                part.load_state_dict(json.loads((checkpoint.path / part.state_file).read_text()))
        elif part.state_key in state:
            part.load_state_dict(state[part.state_key])
    restore_rng(state["rng"], task_env=task_env, model=model)
