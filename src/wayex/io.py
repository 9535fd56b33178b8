"""Atomic file writes: a reader sees the old file or the complete new one, never half of one."""

from __future__ import annotations

import contextlib
import json
import os
import re
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

import yaml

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
    untouched.

    :param path: the final destination.
    :param suffix: suffix for the temporary name (some writers, e.g. ``np.savez``, add their own
        extension unless the name already ends with it).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix + ".tmp", dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would make results unreadable to others
    try:
        yield tmp
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()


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
