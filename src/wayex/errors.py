"""Errors that wayex raises for bad user input.

The CLI prints a :class:`WayexError` as one line (no traceback): its message must say what is
wrong and how to fix it.
"""

from __future__ import annotations


class WayexError(Exception):
    """A problem with what the user asked for (a file, a task name, an option), not a bug."""


class DemoError(WayexError, ValueError):
    """A demonstration that cannot be used: missing, malformed, or not matching its task."""


class TaskError(WayexError, KeyError):
    """An unknown task id, or a task asked for something it cannot do."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class RunFolderError(WayexError, FileExistsError):
    """A run folder that would be overwritten, or that is not a wayex run folder."""


class ConfigError(WayexError, ValueError):
    """An option, or a combination of options, that a run cannot use (an unknown method, ...)."""


class RunFileError(RunFolderError):
    """A file of a run folder that cannot be used: truncated, damaged, or edited into something
    the run was not trained with. Its message names the file and what to do about it."""
