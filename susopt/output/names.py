"""The rule for names that become file names, C identifiers and words of generated commands.

A name chosen by the user that susopt turns into a file name, a C identifier
or an argument of a command it prints (the executable of ``susopt export``,
an FMU's model identifier and its ``.fmu`` / ``.so`` files) must match
:data:`IDENTIFIER`: ASCII letters, digits and underscores, not starting with
a digit, at most 64 characters. Such a name holds no path separator, no
``..``, no space, quote, shell operator or option dash, and no non-ASCII
letter, so it is the same file on every file system, a valid C identifier
and one word in any shell; anything else is refused before any work with
one line (:func:`check_identifier`; the caller raises it as a
:class:`susopt.errors.ConfigError` naming the key). Commands susopt prints
quote every argument besides (:func:`shell_command`).

The files a command writes into its output folder have fixed names of
:data:`FILE_NAME` (:func:`check_file_name`, a guard of
:class:`susopt.output.folder.OutputFolder`).
"""

from __future__ import annotations

import re
import shlex

IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")
"""A user-chosen name that becomes a file name and a C identifier."""

FILE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,127}")
"""A file of an output folder: one path component of ASCII letters, digits,
``_``, ``.`` and ``-``, not starting with a dot or a dash."""


def check_identifier(name, what: str) -> str | None:
    """A problem with ``name`` as the name of ``what`` (e.g. "an FMU"), or
    None when it matches :data:`IDENTIFIER`."""
    if isinstance(name, str) and IDENTIFIER.fullmatch(name):
        return None
    return (f"{name!r} cannot name {what} (such names become file names, C identifiers and words of build "
            "commands): use at most 64 ASCII letters, digits and underscores, not starting with a digit")


def check_file_name(name: str) -> None:
    """Raise ValueError unless ``name`` is a :data:`FILE_NAME` (never ``..``)."""
    if not FILE_NAME.fullmatch(name) or name == "..":
        raise ValueError(f"{name!r} is not a file name of an output folder (ASCII letters, digits, _ . -)")


class Glob(str):
    """A constant file pattern of susopt's own (e.g. ``osqp/src/*.c``), which
    :func:`shell_command` leaves for the shell to expand."""


def shell_command(*words: str) -> str:
    """A shell command line of ``words``, each quoted with ``shlex.quote``
    (a :class:`Glob` is left as it is)."""
    return " ".join(w if isinstance(w, Glob) else shlex.quote(str(w)) for w in words)
