"""Exceptions shared by the library and the command line."""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: a file, a field or a value that cannot be used.

    The message names the file (when there is one), the field and the fix, in one line.
    The command line turns it into exit code 2 and one line on stderr.
    """
