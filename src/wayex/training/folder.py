"""A run folder: the names of its files, its lock, and whether it holds a finished run.

A run writes its folder only while it holds the folder's lock (:class:`RunFolder`): an exclusive
``fcntl.flock`` on ``.wayex.lock``, which holds the owner's pid. The kernel releases it when the
owner ends, however it ends, so a second run into the same folder is refused at once with the
owner's pid, and the lock of a process that was killed is taken over (and said so).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from wayex.errors import RunFolderError
from wayex.io import is_temp_file, remove_temp_files, write_files_atomic, write_json_atomic
from wayex.training.lock import LOCK_FILE, FolderLock, in_use, live_owner

CONFIG_FILE = "config.yaml"
MODEL_FILE = "model.zip"
DEMO_FILE = "demo.npz"
REWARDER_FILE = "rewarder_state.npz"
CURRICULUM_FILE = "curriculum_state.json"
SUMMARY_FILE = "summary.json"
EVALUATIONS_FILE = "evaluations.csv"
LEARNING_CURVE_FILE = "learning_curve.png"
BEST_MODEL_FILE = "best_model.zip"
BEST_REWARDER_FILE = "best_rewarder_state.npz"
BEST_FILE = "best.json"
"""The evaluation row of ``best_model.zip`` (and of the thresholds it acted with), written after them."""
TB_DIR = "tb"
PREVIOUS_PREFIX = "previous-"
"""``--restart`` moves a run's files into ``previous-<n>/`` of its folder (n = 1, 2, ...)."""

_OUTPUTS = (EVALUATIONS_FILE, LEARNING_CURVE_FILE, SUMMARY_FILE, MODEL_FILE, REWARDER_FILE, CURRICULUM_FILE,
            BEST_FILE, BEST_MODEL_FILE, BEST_REWARDER_FILE)


def _nothing_but_debris(path: Path) -> bool:
    """Whether a folder holds nothing a run wrote (a stale lock file or a killed write's temporary files)."""
    return all(entry.name == LOCK_FILE or (entry.is_file() and is_temp_file(entry.name)) for entry in path.iterdir())


class RunFolder:
    """A run folder, locked by this process for as long as it writes it (a context manager that releases it).

    Take one with :meth:`claim` (a new run) or :meth:`open` (an existing one).

    :param path: the folder.
    """

    def __init__(self, *, path: str | Path) -> None:
        self.path = Path(path)
        self._lock = FolderLock(path=self.path / LOCK_FILE)
        self._created: list[Path] = []
        self._before: frozenset[str] | None = None  # a new run's folder: what was in it before (see discard)

    @classmethod
    def claim(cls, path: str | Path) -> RunFolder:
        """The locked folder of a new run: created (with its missing parents) unless it exists empty.

        Two runs that both find the folder empty both lock it: one wins and the other is refused
        with its pid; a run that finds it written while it waited for the lock is refused too.

        :param path: the run folder.
        :raises RunFolderError: if it holds anything, or another process holds its lock.
        """
        folder = cls(path=path)
        _refuse_written(folder.path)  # before anything is created
        for _ in range(3):
            folder._make()
            try:
                folder._lock.acquire()
                break
            except FileNotFoundError:  # the run that held it removed the folder (its checks failed)
                continue
        else:
            raise RunFolderError(f"run folder {str(folder.path)!r} keeps disappearing; try again")
        try:
            _refuse_written(folder.path)
            folder._report_stale()
            remove_temp_files(folder.path)
            folder._before = frozenset(entry.name for entry in folder.path.iterdir())
        except BaseException:
            folder.release()
            raise
        return folder

    @classmethod
    def open(cls, path: str | Path) -> RunFolder:
        """The locked folder of an existing run (to resume it).

        :param path: the run folder.
        :raises RunFolderError: if it is no wayex run folder, or another process holds its lock.
        """
        folder = cls(path=path)
        if not (folder.path / CONFIG_FILE).is_file():
            raise RunFolderError(f"{str(folder.path)!r} is not a wayex run folder: {CONFIG_FILE} is missing")
        folder._lock.acquire()
        folder._report_stale()
        return folder

    def _make(self) -> None:
        """Create the folder and its missing parents, noting which this process made."""
        for parent in reversed([p for p in (self.path, *self.path.parents) if not p.exists()]):
            try:
                parent.mkdir()
                self._created.append(parent)
            except FileExistsError:
                pass  # made by a run racing this one: the lock decides

    def _report_stale(self) -> None:
        if self._lock.stale_owner is not None:
            print(f"wayex: run folder {str(self.path)!r}: process {self._lock.stale_owner} ended without releasing "
                  "its lock (killed or crashed); this run takes it over", file=sys.stderr, flush=True)

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def release(self) -> None:
        """Give up the lock (another run may write the folder from now on)."""
        self._lock.release()

    def discard(self) -> None:
        """Remove what this run wrote into a folder it claimed, and the folder if it made it; release the lock.

        Only for a new run's folder: what was in it before (stale debris) stays.
        """
        if self._before is None or not self._lock.held:
            raise RuntimeError("discard() is for a new run's folder that this process holds")
        for entry in self.path.iterdir():
            if entry.name in self._before or entry.name == LOCK_FILE:
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
        self.release()
        for created in reversed(self._created):
            try:
                created.rmdir()
            except OSError:  # written by someone else since, or made by a racing run: not ours to remove
                break

    def remove_temp_files(self) -> list[Path]:
        """Delete the temporary files that writes cut short by a kill left behind (wayex's own names only)."""
        return remove_temp_files(self.path)

    def set_aside(self) -> Path:
        """Move every file of the run into ``previous-<n>/`` (``--restart``); ``config.yaml`` and
        ``demo.npz`` stay (copied), so that the run starts over with them.

        :return: the folder that now holds the old files.
        """
        taken = [int(p.name[len(PREVIOUS_PREFIX):]) for p in self.path.glob(PREVIOUS_PREFIX + "*")
                 if p.name[len(PREVIOUS_PREFIX):].isdigit()]
        aside = self.path / f"{PREVIOUS_PREFIX}{max(taken, default=0) + 1}"
        aside.mkdir()
        for name in (CONFIG_FILE, DEMO_FILE):  # copied first: the folder stays a run folder throughout
            if (self.path / name).is_file():
                shutil.copy2(self.path / name, aside / name)
        for entry in sorted(self.path.iterdir()):
            if entry.name in (LOCK_FILE, CONFIG_FILE, DEMO_FILE) or entry.name.startswith(PREVIOUS_PREFIX):
                continue
            os.replace(entry, aside / entry.name)
        return aside

    def clear_outputs(self) -> None:
        """Remove what an attempt killed before its first checkpoint wrote (it starts again from step 0)."""
        from wayex.training.checkpoint import remove_checkpoints

        for name in _OUTPUTS:
            (self.path / name).unlink(missing_ok=True)
        if (self.path / TB_DIR).is_dir():
            shutil.rmtree(self.path / TB_DIR)
        remove_checkpoints(self.path)

    def save_policy(
        self, model: Any, rewarder: Any | None, *, json_files: dict[str, Any] | None = None, model_name: str = MODEL_FILE,
        rewarder_name: str = REWARDER_FILE, before_replace: Callable[[], None] | None = None,
    ) -> None:
        """Save an SB3 model, its waypoint rewarder's state and JSON files together: all of them, or
        where one cannot be written (a full disk), none, the files as they were.

        :param model: the model.
        :param rewarder: the rewarder, or None (a method without waypoints).
        :param json_files: JSON files to write with them (name -> data).
        :param model_name: the model's file name.
        :param rewarder_name: the rewarder state's file name.
        :param before_replace: called once every file is written, before the first is renamed into place.
        :raises WriteError: naming the file, if its disk is full or it may not be written.
        """
        writes: list[tuple[Path, str, Callable[[Path], None]]] = [(self.path / model_name, ".zip", model.save)]
        if rewarder is not None:
            state = rewarder.state_dict()
            writes.append((self.path / rewarder_name, ".npz", lambda tmp: _write_npz(tmp, state)))
        for name, data in (json_files or {}).items():
            text = json.dumps(data, indent=2) + "\n"
            writes.append((self.path / name, "", lambda tmp, text=text: tmp.write_text(text, encoding="utf-8")))
        write_files_atomic(writes, before_replace=before_replace)

    def write_json(self, name: str, data: Any) -> None:
        """Write a JSON file into the folder atomically.

        :param name: its file name.
        :param data: anything :func:`json.dumps` accepts.
        """
        write_json_atomic(self.path / name, data)

    def write_summary(self, summary: dict[str, Any]) -> None:
        """Write ``summary.json``, the last file of an attempt.

        :param summary: the run's summary.
        """
        self.write_json(SUMMARY_FILE, summary)


def _write_npz(path: Path, arrays: dict[str, Any]) -> None:
    with open(path, "wb") as handle:  # a handle: np.savez would add .npz to a temporary name
        np.savez(handle, **arrays)


def _refuse_written(path: Path) -> None:
    if path.exists() and (not path.is_dir() or not _nothing_but_debris(path)):
        owner = live_owner(path) if path.is_dir() else None
        if owner is not None:  # a run is writing it now: say which, as the lock would
            raise in_use(path, owner)
        raise RunFolderError(f"run folder {str(path)!r} already exists and is not empty: choose another --out or remove it")


def run_dir_of(config: Any) -> Path:
    """The run folder a config writes to (``--out``, else ``runs/<run name>``).

    :param config: a :class:`~wayex.training.config.TrainConfig`.
    """
    return Path(config.run.out) if config.run.out else Path("runs") / config.run_name


def check_run_dir(config: Any) -> Path:
    """The run folder a config writes to, refusing one that already holds anything.

    :param config: a :class:`~wayex.training.config.TrainConfig`.
    :raises RunFolderError: if the folder exists and is not empty.
    """
    run_dir = run_dir_of(config)
    _refuse_written(run_dir)
    return run_dir


def read_config(run_dir: str | Path) -> Any:
    """The :class:`~wayex.training.config.TrainConfig` saved in a run folder, every setting's type checked.

    :param run_dir: the run folder.
    :raises RunFolderError: if it has no readable ``config.yaml``.
    """
    from wayex.training.config_file import read_config as read_config_file

    return read_config_file(Path(run_dir) / CONFIG_FILE)


def read_summary(run_dir: str | Path) -> dict[str, Any]:
    """``summary.json`` of a run.

    :param run_dir: the run folder.
    """
    return json.loads((Path(run_dir) / SUMMARY_FILE).read_text())


def is_finished(run_dir: str | Path, config: Any) -> bool:
    """Whether a run folder holds a run that trained its whole budget (not interrupted).

    :param run_dir: the run folder.
    :param config: its config.
    """
    path = Path(run_dir) / SUMMARY_FILE
    if not path.is_file():
        return False
    try:
        summary = json.loads(path.read_text())
    except ValueError:
        return False
    return not summary.get("interrupted", True) and int(summary.get("timesteps", -1)) >= config.steps


def trained_steps(run_dir: str | Path) -> int:
    """The env steps a run folder's latest files come from: ``summary.json``'s (a run that stopped),
    else its last evaluation's (the model is saved at each), 0 where it has neither.

    :param run_dir: the run folder.
    """
    from wayex.training.plots import read_evaluations

    try:
        return int(read_summary(run_dir)["timesteps"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    try:
        rows = read_evaluations(Path(run_dir) / EVALUATIONS_FILE)
        return max((int(row["timesteps"]) for row in rows), default=0)
    except (OSError, ValueError, KeyError, TypeError):
        return 0


def restore_rewarder(rewarder: Any, path: Path) -> None:
    """Put back the thresholds and counters saved in ``path`` (a run folder's or a checkpoint's).

    :param rewarder: the run's rewarder, as built.
    :param path: an ``.npz`` of its :meth:`state_dict`.
    """
    with np.load(path) as state:
        rewarder.load_state_dict(dict(state))


def forget_stale_best(run_dir: Path, evaluation: Any) -> None:
    """After a resume: keep the best policy's files only if they are the checkpoint's best.

    A run killed after an evaluation that set a new best but before the checkpoint that follows
    it has best files from an evaluation the resumed run drops (and evaluates again). They are
    removed, and the next evaluation sets the best anew.

    :param run_dir: the run folder.
    :param evaluation: the run's evaluation callback, its state restored.
    """
    saved = json.loads((run_dir / BEST_FILE).read_text()) if (run_dir / BEST_FILE).is_file() else None
    if evaluation.best_row is None or saved is None or int(saved["timesteps"]) != int(evaluation.best_row["timesteps"]):
        for name in (BEST_FILE, BEST_MODEL_FILE, BEST_REWARDER_FILE):
            (run_dir / name).unlink(missing_ok=True)
        evaluation.best_row = None
