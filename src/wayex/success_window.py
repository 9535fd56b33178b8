"""The window of episode outcomes that each curriculum rule reads: Eq. 4's, the demo starts' and
the forward curriculum's share."""

from __future__ import annotations


def close_window(window: list[bool], success: bool, size: int) -> float | None:
    """Add one episode's outcome to ``window``; once it holds ``size``, empty it and return its success rate.

    >>> window = []
    >>> [close_window(window, success, 2) for success in (True, False, True)], window
    ([None, 0.5, None], [True])

    :param window: the open window, changed in place.
    :param success: whether the episode reached the goal.
    :param size: episodes per window.
    :return: the closed window's success rate, or None while it is open.
    """
    window.append(bool(success))
    if len(window) < size:
        return None
    rate = sum(window) / len(window)
    window.clear()
    return rate
