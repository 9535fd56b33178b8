"""Checks on demonstration data: numeric, finite, well-shaped arrays, matching feature names, and readable files.

:mod:`wayex.demo` builds, saves and loads demonstrations; the checks it makes on an array handed
to :class:`~wayex.demo.Demonstration` and on the contents of a .npz file (its arrays' dtypes,
its JSON metadata) live here, each raising :class:`~wayex.errors.DemoError` with a message that
says what is wrong and how to fix it.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from wayex.errors import DemoError

MAX_MAGNITUDE = 1e6
"""The largest absolute value a demonstration's arrays may hold. They are metres, radians, actions
in [-1, 1] and simulator positions and velocities: a value beyond this is a corrupt or mis-scaled
array, which would otherwise pass as a demo and swamp every waypoint distance."""
HOW_TO_MAKE_ONE = (
    "make one with `wayex demo record TASK --out FILE`, or from your own states with "
    "`Demonstration.from_states` and `save_demos` (README, \"Demonstrations from elsewhere\")"
)


def check_finite(name: str, array: np.ndarray | None, where: str) -> None:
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


def feature_mismatch(where: str, task_id: str, have: Sequence[str], want: Sequence[str]) -> str | None:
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


def as_floats(name: str, values: Any, where: str) -> np.ndarray:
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


def per_step_array(name: str, values: Any, *, rows: int, shape: str, where: str) -> np.ndarray | None:
    """``values`` as a finite float64 array of ``rows`` rows (one per step or state), or None if it is None.

    :raises DemoError: naming the expected ``shape`` where it is not 2-D with ``rows`` rows, or not finite.
    """
    if values is None:
        return None
    array = as_floats(name, values, where)
    if array.ndim != 2 or array.shape[0] != rows:
        raise DemoError(f"{where}: {name} must have shape {shape}, got {array.shape}")
    check_finite(name, array, where)
    return array


def read_npz(file: Path) -> dict[str, np.ndarray]:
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
            raise DemoError(f"{not_a_demo} (it is not a NumPy .npz archive): {HOW_TO_MAKE_ONE}") from None
        if not isinstance(loaded, np.lib.npyio.NpzFile):
            raise DemoError(f"{not_a_demo} (it holds a single NumPy array, as a .npy file does): {HOW_TO_MAKE_ONE}")
        contents: dict[str, np.ndarray] = {}
        with loaded as data:
            for key in data.files:
                try:
                    contents[key] = data[key]
                except ValueError:
                    raise DemoError(
                        f"{not_a_demo}: its array {key!r} holds Python objects, which a demo never does: {HOW_TO_MAKE_ONE}"
                    ) from None
                except (zipfile.BadZipFile, zlib.error, OSError, EOFError) as exc:
                    raise DemoError(f"{damaged}: its array {key!r} cannot be read ({exc}); {again}") from None
    return contents


def stored_numbers(name: str, array: np.ndarray, where: str, *, kinds: str = "iuf", what: str = "numbers") -> np.ndarray:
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
            f"(e.g. {array.reshape(-1)[:1].tolist()}): it was not written by `wayex demo record`; {HOW_TO_MAKE_ONE}"
        )
    return array


def read_meta(raw: np.ndarray, where: str) -> tuple[str, tuple[str, ...], list[str]]:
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
