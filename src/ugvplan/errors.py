"""Exceptions shared by the library and the command line."""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: a file, a field or a value that cannot be used.

    The message names the file (when there is one), the field and the fix, in one line.
    The command line turns it into exit code 2 and one line on stderr.
    """


class OutputError(InputError):
    """An output that cannot be written: the disk is full, or its folder is not writable.

    The user frees space (or fixes the folder) and re-runs, so it is a user error; unlike
    a bad input it is no fault of one mission, so a batch of missions stops at it.
    """
