"""Atomic file writes: a reader sees the old file or the complete new one, never half of one."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

import yaml

from wayex.errors import WayexError

DISK_PROBLEMS = {
    errno.ENOSPC: ("its disk is full (no space left on device)", "free space on that disk"),
    errno.EDQUOT: ("this user's disk quota is full", "free space within the quota (or have it raised)"),
    errno.EACCES: ("permission denied", "give this user read and write access to it and its folder"),
    errno.EPERM: ("permission denied", "give this user read and write access to it and its folder"),
    errno.EROFS: ("its file system is read-only", "make that file system writable"),
}
"""What each errno of a read or write that wayex cannot work around means, and what the user does about it."""


class WriteError(WayexError, OSError):
    """A file that could not be written: its disk is full, or this user may not write it.

    An :class:`OSError` too, so that code catching one still does.

    :param message: the whole one-line message.
    :param path: the file that could not be written.
    :param problem: what was wrong, in words (:data:`DISK_PROBLEMS`).
    :param fix: what to do about it, in words.
    """

    def __init__(self, message: str, *, path: str | os.PathLike[str] | None = None, problem: str = "", fix: str = "") -> None:
        super().__init__(message)
        self.path = None if path is None else Path(path)
        self.problem = problem
        self.fix = fix


def disk_problem(error: BaseException) -> tuple[str, str] | None:
    """What an error of a read or write means and what to do, where it is the disk's or a
    permission's (:data:`DISK_PROBLEMS`); None for any other error.

    :param error: any exception.
    """
    if isinstance(error, WayexError) or not isinstance(error, OSError):
        return None
    return DISK_PROBLEMS.get(error.errno) if error.errno is not None else None


@contextlib.contextmanager
def writing(path: str | os.PathLike[str]) -> Iterator[None]:
    """Turn a full disk or a refused permission while writing ``path`` into one :class:`WriteError` naming it.

    :param path: the file being written (named in the message, whatever file the error came from).
    """
    try:
        yield
    except OSError as error:
        # a WriteError of a temporary file or of one part of ``path``: ``path`` is the name the user knows
        found = (error.problem, error.fix) if isinstance(error, WriteError) else disk_problem(error)
        if found is None:
            raise
        problem, fix = found
        raise WriteError(f"cannot write {str(path)!r}: {problem}; {fix}", path=path, problem=problem, fix=fix) from error


TEMP_FILE_PATTERNS = (
    re.compile(r"\.(?P<target>.+)\.[a-z0-9_]{8}(\.[A-Za-z0-9]+)?\.tmp"),
    re.compile(r"\.(?P<target>.+)\.partial(\.[A-Za-z0-9]+)?"),
)
"""The names of the temporary files wayex writes beside a file: :func:`atomic_path`'s
``.<name>.<8 random characters>[suffix].tmp``, and the ``.<stem>.partial.zip`` of older model
saves. A write cut short by a kill leaves one; :func:`remove_temp_files` removes them."""


def is_temp_file(name: str) -> bool:
    """Whether a file name is one of wayex's own temporary names (:data:`TEMP_FILE_PATTERNS`).

    >>> is_temp_file(".curriculum_state.json.k3j_a9x2.tmp"), is_temp_file(".model.partial.zip"), is_temp_file(".notes.tmp")
    (True, True, False)

    :param name: a file name (no folder).
    """
    return any(pattern.fullmatch(name) for pattern in TEMP_FILE_PATTERNS)


def remove_temp_files(folder: str | os.PathLike[str]) -> list[Path]:
    """Delete the temporary files of cut-short writes in ``folder`` (not in its subfolders).

    :param folder: a folder (a missing one holds none).
    :return: the files removed.
    """
    path = Path(folder)
    removed = []
    for entry in path.iterdir() if path.is_dir() else ():
        if is_temp_file(entry.name) and entry.is_file() and not entry.is_symlink():
            entry.unlink(missing_ok=True)
            removed.append(entry)
    return removed


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``.

    The temporary file lives in the same folder so that :func:`os.replace` is a rename on one
    file system (atomic on POSIX). On an exception the temporary file is removed and ``path`` is
    untouched; a full disk or a refused permission is a :class:`WriteError` that names ``path``.

    :param path: the final destination.
    :param suffix: suffix for the temporary name (some writers, e.g. ``np.savez``, add their own
        extension unless the name already ends with it).
    """
    target = Path(path)
    with writing(target):
        tmp = _temp_beside(target, suffix)
        try:
            yield tmp
            _sync(tmp)
            os.replace(tmp, target)
        finally:
            tmp.unlink(missing_ok=True)


def _temp_beside(target: Path, suffix: str) -> Path:
    """A new empty temporary file beside ``target``, with the permissions of a file written plainly."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix + ".tmp", dir=target.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_name, 0o666 & ~umask)  # mkstemp's 0600 would make results unreadable to others
    return Path(tmp_name)


def _sync(path: Path) -> None:
    # a full disk may only show at fsync (delayed allocation): the file counts as written after it
    with open(path, "rb+") as handle:
        os.fsync(handle.fileno())


def write_files_atomic(
    writes: list[tuple[str | os.PathLike[str], str, Callable[[Path], None]]], *, before_replace: Callable[[], None] | None = None,
) -> None:
    """Write several files that belong together: each whole to a temporary file first, then all
    renamed into place, so that a write that fails (a full disk) leaves every one of them as it was.

    :param writes: ``(path, suffix, write)`` per file: ``write(tmp)`` writes the file to ``tmp``
        (``suffix`` as for :func:`atomic_path`).
    :param before_replace: called once every file is written and synced, before the first rename.
    :raises WriteError: naming the file that could not be written, if its disk is full or it may not be written.
    """
    done: list[tuple[Path, Path]] = []
    try:
        for path, suffix, write in writes:
            target = Path(path)
            with writing(target):
                done.append((_temp_beside(target, suffix), target))
                write(done[-1][0])
                _sync(done[-1][0])
        if before_replace is not None:
            before_replace()
        for tmp, target in done:
            with writing(target):
                os.replace(tmp, target)
    finally:
        for tmp, _ in done:
            tmp.unlink(missing_ok=True)


def write_bytes_atomic(path: str | os.PathLike[str], writer: Callable[[BinaryIO], None]) -> None:
    """Write a file atomically through ``writer(handle)``.

    :param path: the final destination.
    :param writer: called with an open binary handle on the temporary file.
    """
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        writer(handle)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically.

    :param path: the final destination.
    :param text: the whole content.
    """
    write_bytes_atomic(path, lambda handle: handle.write(text.encode("utf-8")))


def write_json_atomic(path: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as indented JSON atomically.

    :param path: the final destination.
    :param data: anything :func:`json.dumps` accepts.
    """
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=False) + "\n")


def write_yaml_atomic(path: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as YAML atomically.

    :param path: the final destination.
    :param data: plain Python data (dicts, lists, scalars).
    """
    write_text_atomic(path, yaml.safe_dump(data, sort_keys=False))
