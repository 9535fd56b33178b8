"""A run folder's lock: an exclusive, non-blocking ``fcntl.flock`` on ``.wayex.lock``, which holds the owner's pid.

The kernel releases a ``flock`` when its owner ends, however it ends (SIGKILL included): a lock file
whose lock nobody holds but which names a pid is the stale lock of a run that was killed.
"""

from __future__ import annotations

import fcntl
import os
import time
from pathlib import Path

from wayex.errors import RunFolderError

LOCK_FILE = ".wayex.lock"
_OWNER_WAIT_S = 1.0
"""How long a refused run waits for the owner's pid to appear (the owner writes it right after locking)."""


def _owner(fd: int) -> int | None:
    text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    return int(text) if text.isdigit() else None


def in_use(folder: Path, owner: int | None) -> RunFolderError:
    """The error of a run refused because another one is training into its folder.

    :param folder: the run folder.
    :param owner: the other run's pid (None: not known).
    """
    who = f"process {owner}" if owner is not None else "another process"
    stop = f"stop it with `kill {owner}`" if owner is not None else "stop it"
    return RunFolderError(
        f"run folder {str(folder)!r} is in use by {who}, which is training into it: "
        f"wait for that run to end or {stop}, or choose another --out"
    )


def live_owner(folder: Path) -> int | None:
    """The pid in a folder's lock file if that process is alive (read only: a probe by locking
    could make a run that takes the lock at the same moment fail).

    :param folder: a run folder.
    """
    try:
        text = (folder / LOCK_FILE).read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None
    if not text.isdigit() or int(text) == os.getpid():
        return None
    try:
        os.kill(int(text), 0)
    except ProcessLookupError:
        return None
    except PermissionError:
        pass  # alive, another user's
    return int(text)


class FolderLock:
    """An exclusive, non-blocking ``flock`` on one file, which holds the owner's pid.

    :param path: the lock file (created if missing).
    """

    def __init__(self, *, path: Path) -> None:
        self.path = path
        self._fd: int | None = None
        self.stale_owner: int | None = None
        """The pid a lock file held when this process took it: a process that ended without releasing it."""

    @property
    def held(self) -> bool:
        """Whether this process holds the lock."""
        return self._fd is not None

    def acquire(self) -> None:
        """Take the lock, or raise at once naming its owner.

        :raises RunFolderError: if another process holds it.
        :raises FileNotFoundError: if the lock file's folder is gone.
        """
        for _ in range(10):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = _owner(fd)
                deadline = time.monotonic() + _OWNER_WAIT_S
                while owner is None and time.monotonic() < deadline:
                    time.sleep(0.02)
                    owner = _owner(fd)
                os.close(fd)
                raise in_use(self.path.parent, owner) from None
            # the owner before us unlinks the file it locked when it releases it: a lock on that
            # unlinked file guards nothing, so take the one the path names now
            try:
                current = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                current = False
            if not current:
                os.close(fd)
                continue
            previous = _owner(fd)
            self.stale_owner = previous if previous is not None and previous != os.getpid() else None
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            self._fd = fd
            return
        raise RunFolderError(f"run folder {str(self.path.parent)!r}: its lock keeps changing hands; try again")

    def release(self) -> None:
        """Give the lock up and remove its file (a no-op when not held)."""
        if self._fd is None:
            return
        try:
            if os.stat(self.path).st_ino == os.fstat(self._fd).st_ino:
                os.unlink(self.path)  # while still locked: a process waiting on it then takes a new file
        except FileNotFoundError:
            pass
        os.close(self._fd)
        self._fd = None
