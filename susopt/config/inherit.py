"""Config inheritance: ``extends = "base.toml"`` and the TOML text of a merged config.

A config names the config it inherits at its top level (``extends``, a path
relative to its own file); the base may extend another (a chain). The tables
merge key by key, the file lower in the chain (the one that extends) winning:

- a table given in both files is merged key by key, recursively;
- every other value is replaced whole: numbers, strings, **lists** (a list is
  never merged element by element: ``[tune.variables]`` bounds, ``tables``,
  ``[[tune.scenarios]]``) and a table by a non-table;
- a table whose ``kind`` changes (``[road] kind = "sine"`` over a bump) is
  replaced whole: its keys depend on its kind;
- ``name`` is not inherited: a study is named after its own file unless it
  sets ``name``.

:func:`read` returns a :class:`Source`: the merged tables, the chain of files
and, for every key path, the file that wrote it, so that an error about a key
names that file (:meth:`Source.errors`): a wrong key inherited from the base
is reported in the base, at its key path. A cycle (``a.toml`` extends
``b.toml``, which extends ``a.toml``) is refused naming both files.
:func:`dumps` writes merged tables back as TOML (``run.json``, the workers of
a distributed sweep).
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from . import budget

KEY = "extends"
"""The top-level key that names the base config."""

NOT_INHERITED = ("name",)
"""Top-level keys a config never takes from its base."""

_TOKEN = re.compile(r"\[(\d+)\]|([^.\[\]]+)")


@dataclass(frozen=True)
class Source:
    """A config with what it extends merged in.

    ``data``: the merged tables (``extends`` removed); ``files``: the chain,
    the file read first (the one given) then its base, the base's base…;
    ``folder``: where relative file names of the config are resolved (the
    given file's folder); ``origins``: key path (tuple of names and list
    indices) -> the file that wrote it (a table given in several files: the
    lowest in the chain).
    """

    data: dict
    files: tuple[Path, ...]
    folder: Path
    origins: dict

    @property
    def path(self) -> Path:
        """The config given (the first file of the chain)."""
        return self.files[0]

    @property
    def bases(self) -> tuple[Path, ...]:
        """The files this config extends, nearest first (empty: it extends none)."""
        return self.files[1:]

    def origin(self, key: str) -> Path:
        """The file where the key path ``key`` (``"model.params.damping"``,
        ``"tune.scenarios[1].road"``) was written: that of its longest prefix
        present in the merged config (a missing key: the table that lacks it)."""
        parts = _parts(key)
        for n in range(len(parts), 0, -1):
            if parts[:n] in self.origins:
                return self.origins[parts[:n]]
        return self.path

    def locate(self, error: ConfigError) -> ConfigError:
        """``error`` naming the file that wrote its key (itself when that is the given file,
        or when it names another file already, e.g. a data file)."""
        if not self.bases or error.file != str(self.path):
            return error
        origin = self.origin(error.key)
        if origin == self.path:
            return error
        return type(error)(origin, error.key, error.problem)

    @contextmanager
    def errors(self):
        """Re-raise every :class:`ConfigError` of the block from the file that wrote its key."""
        try:
            yield
        except ConfigError as error:
            located = self.locate(error)
            if located is error:
                raise
            raise located from None

    def rebase(self, patterns) -> None:
        """Keep file names written in a base in another folder pointing at the
        same file: each string value at one of the key ``patterns``
        (``"identify.data"``, ``"controllers.*.params"``: ``*`` any name) that
        is a relative path written in a base is rewritten relative to ``folder``."""
        for pattern in patterns:
            for path in _matches(self.data, tuple(pattern.split("."))):
                parent, name = _parent(self.data, path), path[-1]
                origin = self.origins.get(path, self.path)
                value = parent[name]
                if origin == self.path or not isinstance(value, str) or Path(value).is_absolute():
                    continue
                moved = os.path.relpath(Path(origin).parent / value, self.folder)
                if Path(moved) != Path(value):
                    parent[name] = Path(moved).as_posix()

    def text(self) -> str:
        """The merged config as TOML text (:func:`dumps`)."""
        return dumps(self.data)


def read(source, folder: Path | None = None) -> Source:
    """The config ``source`` (a TOML file path, or a dict of tables read as a file
    ``<dict>`` in ``folder``, default the working directory) with the configs it
    extends merged in (see the module doc). Raises :class:`ConfigError`."""
    if isinstance(source, dict):
        check_depth(source, Path("<dict>"))
        return _expand(dict(source), Path("<dict>"), Path.cwd() if folder is None else folder, ())
    path = Path(source)
    return _expand(read_toml(path), path, path.parent, ())


def read_toml(path: Path) -> dict:
    """The tables of one TOML file: at most ``budget.MAX_FILE_BYTES`` bytes and
    ``budget.MAX_DEPTH`` levels of nesting. A missing, unreadable, too large or
    too deep file, or bad TOML, is a one-line :class:`ConfigError` naming it."""
    if not path.is_file():
        raise ConfigError(path, "", "no such file" if not path.exists() else "not a file")
    try:
        size = path.stat().st_size
        if size > budget.MAX_FILE_BYTES:
            raise ConfigError(path, "", f"is {size:,} bytes; a config file of at most "
                              f"{budget.MAX_FILE_BYTES:,} bytes is read")
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(path, "", f"TOML syntax error: {exc}") from None
    except RecursionError:
        raise ConfigError(path, "", _too_deep()) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(path, "", f"cannot read: {exc}") from None
    check_depth(data, path)
    return data


def _too_deep() -> str:
    return f"tables or arrays nested more than {budget.MAX_DEPTH} levels deep"


def check_depth(data, path) -> None:
    """Refuse ``data`` nested more than ``budget.MAX_DEPTH`` levels (counted
    without recursion, so any depth is refused in one line)."""
    stack = [(data, 1)]
    while stack:
        value, depth = stack.pop()
        if depth > budget.MAX_DEPTH:
            raise ConfigError(path, "", _too_deep())
        children = value.values() if isinstance(value, dict) else value if isinstance(value, list) else ()
        stack.extend((child, depth + 1) for child in children if isinstance(child, (dict, list)))


def _expand(data: dict, path: Path, folder: Path, seen: tuple[Path, ...]) -> Source:
    """``data`` (the file ``path``) merged over the chain it extends; ``seen``: the
    files that extend it, to refuse a cycle."""
    own = {k: v for k, v in data.items() if k != KEY}
    origins = _origins(own, path)
    if KEY not in data:
        return Source(own, (path,), folder, origins)
    base = _base(data[KEY], path, folder, seen)
    parent = _expand(read_toml(base), base, base.parent, seen + (path,))
    inherited = {k: v for k, v in parent.data.items() if k not in NOT_INHERITED}
    kept = {p: f for p, f in parent.origins.items() if p[0] not in NOT_INHERITED}
    merged, origins = _merge(inherited, kept, own, path, ())
    return Source(merged, (path, *parent.files), folder, origins)


def _base(value, path: Path, folder: Path, seen: tuple[Path, ...]) -> Path:
    """The file named by ``extends = value`` in ``path``, checked."""
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(path, KEY, f"must be the file name of a config (a string), got {value!r}")
    base = Path(value).expanduser()
    base = base if base.is_absolute() else folder / base
    if not base.is_file():
        raise ConfigError(path, KEY, f"no such file {str(base)!r}" if not base.exists() else
                          f"{str(base)!r} is not a file")
    if _identity(base) == _identity(path):
        raise ConfigError(path, KEY, "a config cannot extend itself")
    if any(_identity(base) == _identity(f) for f in seen):
        chain = " -> ".join(str(f) for f in (*seen, path, base))
        raise ConfigError(path, KEY, f"{str(base)!r} extends this file through its own chain: a cycle ({chain})")
    return base


def _identity(path: Path) -> Path:
    """A file's identity for cycle detection (symbolic links and ``..`` resolved)."""
    return Path(os.path.realpath(path)) if str(path) != "<dict>" else path


def _origins(data: dict, file: Path, prefix: tuple = ()) -> dict:
    """Every key path of ``data`` (tables and values; not into lists) -> ``file``."""
    out = {}
    for key, value in data.items():
        out[prefix + (key,)] = file
        if isinstance(value, dict):
            out.update(_origins(value, file, prefix + (key,)))
    return out


def _merge(base: dict, origins: dict, child: dict, file: Path, prefix: tuple) -> tuple[dict, dict]:
    """``child`` (written in ``file``) over ``base`` (its key paths' files in
    ``origins``), and the merged origins."""
    data, origins = dict(base), dict(origins)
    for key, value in child.items():
        here = prefix + (key,)
        old = data.get(key)
        if isinstance(value, dict) and isinstance(old, dict) and not _kind_changes(old, value):
            data[key], origins = _merge(old, origins, value, file, here)
            origins[here] = file
            continue
        origins = {p: f for p, f in origins.items() if p[:len(here)] != here}
        data[key] = value
        origins[here] = file
        if isinstance(value, dict):
            origins.update(_origins(value, file, here))
    return data, origins


def _kind_changes(old: dict, new: dict) -> bool:
    return "kind" in old and "kind" in new and old["kind"] != new["kind"]


def _parts(key: str) -> tuple:
    """``"a.b[2].c"`` -> ("a", "b", 2, "c")."""
    return tuple(int(index) if index else name for index, name in _TOKEN.findall(key))


def _matches(data, pattern: tuple, prefix: tuple = ()):
    """Key paths of ``data`` matching ``pattern`` (names; ``*`` any name)."""
    if not pattern:
        yield prefix
        return
    if not isinstance(data, dict):
        return
    head, rest = pattern[0], pattern[1:]
    for key in (data if head == "*" else [head] if head in data else []):
        yield from _matches(data[key], rest, prefix + (key,))


def _parent(data: dict, path: tuple) -> dict:
    for key in path[:-1]:
        data = data[key]
    return data


# -- TOML text ---------------------------------------------------------------------------

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def dumps(data: dict) -> str:
    """TOML text of the tables ``data`` (as :func:`tomllib.loads` returns them):
    ``tomllib.loads(dumps(data)) == data``, floats to the last bit."""
    lines: list[str] = []
    _table(lines, data, ())
    return "\n".join(lines).lstrip("\n") + "\n"


def _table(lines: list[str], table: dict, path: tuple) -> None:
    """The values of ``table``, then its sub-tables and arrays of tables."""
    nested = {k: v for k, v in table.items() if isinstance(v, dict) or _is_table_array(v)}
    lines += [f"{_key(k)} = {_value(v)}" for k, v in table.items() if k not in nested]
    for key, value in nested.items():
        here = path + (key,)
        header = ".".join(_key(k) for k in here)
        for item in (value if isinstance(value, list) else [value]):
            lines += ["", f"[[{header}]]" if isinstance(value, list) else f"[{header}]"]
            _table(lines, item, here)


def _is_table_array(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _key(key: str) -> str:
    return key if _BARE.match(key) else _string(key)


def _string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    return '"' + "".join(c if c.isprintable() else f"\\u{ord(c):04x}" for c in escaped) + '"'


def _value(value) -> str:
    """One TOML value (inline: lists and tables inside lists)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML form for {type(value).__name__} {value!r}")
