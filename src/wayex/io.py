"""Atomic file writes: a reader sees the old file or the complete new one, never half of one."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

import yaml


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
