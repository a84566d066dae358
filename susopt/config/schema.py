"""The config schema layer: the TOML table reader, checks and the key registry.

Every problem is a :class:`~susopt.errors.ConfigError` whose message names the
file, the key path and what is wrong, e.g.
``configs/qc.toml: model.params.dampng: unknown key (did you mean `damping`?)``.
The CLI prints it on one line and exits 2.

This module imports nothing of susopt but :mod:`susopt.errors`: the config
layer, the controllers and the jobs import it (never the other way round). Every
table a config can hold is declared here as a :class:`Schema` of :class:`Key`
objects, registered under the table's path (:func:`register`): a key's kind,
default (one place: parsers read it from the key), unit, documentation, allowed
values and check. A schema may also take *entries* of any name (``[tune.constraints]``:
metric = limit), be an array of tables (``[[tune.scenarios]]``) or be one
variant of another table (``[road] kind = "bump"``). The configuration reference
is generated from :data:`SCHEMAS`, so it cannot drift from the code.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable

from ..errors import ConfigError, hint

REQUIRED = object()
"""Default of a :class:`Key` (and of :meth:`Table.get`) that must be given."""

MAX_TEXT = 200
"""Longest accepted string value (characters): a name is a label, not a payload."""


# -- checks: value -> problem text or None --------------------------------------------

# Every check carries ``text``: the allowed values as the reference shows them.

def positive(value) -> str | None:
    return None if value > 0 else f"must be > 0, got {value!r}"


def nonnegative(value) -> str | None:
    return None if value >= 0 else f"must be >= 0, got {value!r}"


def fraction(value) -> str | None:
    return None if 0 <= value <= 1 else f"must be between 0 and 1, got {value!r}"


positive.text, nonnegative.text, fraction.text = "> 0", ">= 0", "0 .. 1"


def interval(low: float, high: float, text: str, low_open: bool = False,
             high_open: bool = False) -> Callable[[Any], str | None]:
    """Check ``low <= value <= high`` (``<`` at an open end); the problem reads
    ``must be {text}, got {value!r}``."""
    def check(value):
        above = value > low if low_open else value >= low
        below = value < high if high_open else value <= high
        return None if above and below else f"must be {text}, got {value!r}"
    check.text = text
    return check


def finite_range(low: float, high: float, unit: str = "") -> Callable[[Any], str | None]:
    """Check ``low <= value <= high`` (a plausibility range; ``unit`` for the message)."""
    suffix = f" {unit}" if unit else ""

    def check(value):
        if low <= value <= high:
            return None
        return f"must be between {low:g} and {high:g}{suffix}, got {value!r}"
    check.text = f"{low:g} .. {high:g}{suffix}"
    return check


def every(*checks) -> Callable[[Any], str | None]:
    """All of ``checks``, the first problem found."""
    def check(value):
        for c in checks:
            problem = c(value)
            if problem:
                return problem
        return None
    check.text = ", ".join(describe(c) for c in checks)
    return check


def describe(check) -> str:
    """The allowed values of a check as text (its ``text``, else its docstring's first line)."""
    text = getattr(check, "text", None) or (check.__doc__ or "").strip().split("\n")[0]
    return text.rstrip(".")


# -- the reader -----------------------------------------------------------------------

def join_dotted(data: dict, names) -> dict:
    """``data`` with TOML's dotted keys joined back: ``damper.rebound_scale =
    [..]`` arrives as {"damper": {"rebound_scale": [..]}}; nested tables whose
    joined key starts one of ``names`` (e.g. model parameters) become one key
    ``"damper.rebound_scale"``. Other keys are kept as they are."""
    out = {}
    for key, value in data.items():
        if isinstance(value, dict) and key not in names and any(n.startswith(key + ".") for n in names):
            for sub, inner in join_dotted({f"{key}.{k}": v for k, v in value.items()}, names).items():
                out[sub] = inner
        else:
            out[key] = value
    return out


class Table:
    """Reader of one TOML table that knows its key path and the keys used.

    ``get`` returns a validated value; ``finish`` rejects the keys nobody
    asked for, naming the closest valid key.
    """

    def __init__(self, data: dict, file, path: str = "", schema: str | None = None):
        self.data, self.file, self.path = data, file, path
        self.schema = re.sub(r"\[\d+\]", "", path) if schema is None else schema
        """Id of the :class:`Schema` this table follows (a parser that picks a
        variant, e.g. ``road.bump`` by ``kind``, sets it)."""
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, problem: str) -> ConfigError:
        return ConfigError(self.file, self.key(name) if name else self.path, problem)

    def __contains__(self, name: str) -> bool:
        return name in self.data

    def get(self, name: str, default: Any = REQUIRED, kind: str = "float",
            choices=None, check: Callable[[Any], str | None] | None = None):
        """Value of ``name`` as ``kind`` (float, int, str, bool, list[float],
        list[str], float_or_list), or ``default`` when absent."""
        self.used.add(name)
        if name not in self.data:
            if default is REQUIRED:
                raise self.error(name, "missing (required)")
            return default
        value = _coerce(self.data[name], kind)
        if value is None:
            raise self.error(name, f"must be {_KIND_TEXT[kind]}, got {_describe(self.data[name])}")
        if isinstance(value, str) and len(value) > MAX_TEXT:
            raise self.error(name, f"is {len(value)} characters long; at most {MAX_TEXT} are accepted")
        if choices is not None and value not in choices:
            near = difflib.get_close_matches(str(value), [str(c) for c in choices], n=1)
            suggestion = f" (did you mean `{near[0]}`?)" if near else ""
            raise self.error(name, f"unknown value {_short(value)}{suggestion}; expected one of: "
                             + ", ".join(map(str, choices)))
        if check is not None:
            problem = check(value)
            if problem:
                raise self.error(name, problem)
        return value

    def table(self, name: str, required: bool = False) -> "Table":
        """Sub-table ``name`` (an empty one when absent)."""
        self.used.add(name)
        if name not in self.data:
            if required:
                raise self.error(name, "missing table (required)")
            return Table({}, self.file, self.key(name), self.child(name))
        if not isinstance(self.data[name], dict):
            raise self.error(name, f"must be a table, got {_describe(self.data[name])}")
        return Table(self.data[name], self.file, self.key(name), self.child(name))

    def child(self, name: str) -> str:
        """Schema id of the sub-table ``name``: the one its :class:`Key` names, the
        entry schema of a table of entries, else this schema's id joined with ``name``."""
        key = lookup(self.schema, name)
        if key is not None and key.schema:
            return key.schema
        return join_path(self.schema, key.name if key is not None and key.name.startswith("<") else name)

    def finish(self, allowed=None):
        """Reject keys that were not read (or not in ``allowed``)."""
        valid = sorted(self.used if allowed is None else set(allowed) | self.used)
        for name in self.data:
            if name not in valid:
                suffix = hint(name, valid, "valid keys") if valid else " (this table takes no keys)"
                raise self.error(name if len(name) <= 40 else name[:40] + "…", f"unknown key{suffix}")


_KIND_TEXT = {
    "float": "a finite number", "int": "an integer", "str": "a string", "bool": "true or false",
    "list[float]": "a list of finite numbers", "list[str]": "a list of strings",
    "float_or_list": "a finite number or a list of finite numbers",
}


def _short(value, limit: int = 60) -> str:
    """repr(value), cut to ``limit`` characters (a 200,000-character value is not echoed)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "…"


def _describe(value) -> str:
    return f"{type(value).__name__} {_short(value)}" if not isinstance(value, dict) else "a table"


def _coerce(value, kind):
    """Value converted to ``kind``, or None when it does not fit."""
    is_num = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == "float":
        return float(value) if is_num and math.isfinite(value) else None
    if kind == "int":
        return value if isinstance(value, int) and not isinstance(value, bool) else None
    if kind == "str":
        return value if isinstance(value, str) else None
    if kind == "bool":
        return value if isinstance(value, bool) else None
    if kind == "list[float]":
        if isinstance(value, list) and value and all(_coerce(v, "float") is not None for v in value):
            return [float(v) for v in value]
        return None
    if kind == "list[str]":
        return list(value) if isinstance(value, list) and all(isinstance(v, str) for v in value) else None
    if kind == "float_or_list":
        return _coerce(value, "float") if not isinstance(value, list) else _coerce(value, "list[float]")
    raise ValueError(kind)


# -- declared keys and the registry --------------------------------------------------

@dataclass(frozen=True)
class Derived:
    """Default of a :class:`Key` that its parser derives from other values
    (e.g. ``[sweep] best``: the first metric); ``text`` says how, for the reference."""

    text: str


_GIVEN_NOT = object()

VALUE_OR_TABLE = {"str|table": "str", "float|table": "float"}
"""Kinds of a key that holds a value or a sub-table, and the kind of its value."""

TABLE_KINDS = ("table", "array", *VALUE_OR_TABLE)
"""Key kinds that are no single value: a sub-table, an array of tables
(``[[...]]``), a string or a sub-table (``objective``), a number or a
sub-table (``motion_ratio``). Their schema is the one at :attr:`Key.schema`
(default: the parent's path joined with the key's name)."""


@dataclass(frozen=True)
class Key:
    """One config key: its name, value kind (a :meth:`Table.get` kind or one of
    :data:`TABLE_KINDS`), default (:data:`REQUIRED`, a value, None for an
    optional key without default, or :class:`Derived`), unit, documentation,
    allowed ``choices`` and a ``check`` (value -> problem or None). ``schema``:
    the schema id of a table-valued key's tables when not the joined path (e.g.
    ``[model.front_damper]`` follows ``model.damper``). The name of an entries
    key (:attr:`Schema.entries`) is a placeholder such as ``<metric>``."""

    name: str
    kind: str = "float"
    default: Any = REQUIRED
    unit: str = ""
    doc: str = ""
    check: Callable[[Any], str | None] | None = None
    choices: tuple | None = None
    schema: str = ""

    def read(self, table: Table, name: str | None = None, default: Any = _GIVEN_NOT, choices=None):
        """This key's value in ``table`` (a sub-table for a ``table`` key).
        ``name``: the entry read (entries keys); ``default``: the derived value,
        only for a key whose default is :class:`Derived` (without it the key
        must be given); ``choices``: allowed values known only at parse time."""
        if default is not _GIVEN_NOT and not isinstance(self.default, Derived):
            raise TypeError(f"key {self.name!r}: its default is declared ({self.default!r}); pass none")
        if default is _GIVEN_NOT:
            default = REQUIRED if isinstance(self.default, Derived) else self.default
        name = self.name if name is None else name
        if self.kind == "table" or (self.kind in VALUE_OR_TABLE and isinstance(table.data.get(name), dict)):
            return table.table(name, required=default is REQUIRED)
        kind = VALUE_OR_TABLE.get(self.kind, self.kind)
        return table.get(name, default, kind, choices or self.choices, self.check)


@dataclass
class Schema:
    """The keys of one table (``path``, e.g. ``"road.bump"``) with its documentation.

    ``entries``: a :class:`Key` for keys of any name (its ``name`` a
    placeholder, its ``doc`` saying which names are allowed); ``array``: the
    table comes as an array (``[[path]]``); ``base`` and ``variant``: this is
    one variant of the table ``base`` (its keys come on top of the base's),
    selected as ``variant`` says (``'kind = "bump"'``); ``file``: the config
    family ("" for simulation configs, ``identify`` for identify configs).
    """

    path: str
    doc: str
    keys: tuple[Key, ...] = field(default_factory=tuple)
    entries: Key | None = None
    array: bool = False
    base: str = ""
    variant: str = ""
    file: str = ""

    @property
    def id(self) -> str:
        """Key in :data:`SCHEMAS`: the path, prefixed ``file:`` outside the simulation configs."""
        return f"{self.file}:{self.path}" if self.file else self.path

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(k.name for k in self.keys)

    def key(self, name: str) -> Key:
        return next(k for k in self.keys if k.name == name)

    def read(self, table: Table, finish: bool = True) -> dict:
        """Every declared value key's value (optional keys without a value omitted)."""
        values = {}
        for key in self.keys:
            if key.kind in TABLE_KINDS:
                continue
            value = key.read(table)
            if value is not None:
                values[key.name] = value
        if finish:
            table.finish()
        return values


SCHEMAS: dict[str, Schema] = {}
"""Schema id (:attr:`Schema.id`) -> :class:`Schema`, for every table a config can hold."""


def register(path: str, doc: str, *keys: Key, entries: Key | None = None, array: bool = False,
             base: str = "", variant: str = "", file: str = "") -> Schema:
    """Declare (or re-declare) the keys of the table at ``path`` (see :class:`Schema`)."""
    schema = Schema(path, doc, tuple(keys), entries, array, base, variant, file)
    SCHEMAS[schema.id] = schema
    return schema


def lookup(schema_id: str, name: str) -> Key | None:
    """The :class:`Key` that declares ``name`` in the schema ``schema_id``: one
    of its keys, of its base's, or its entries key; None if none does."""
    schema = SCHEMAS.get(schema_id)
    while schema is not None:
        if name in schema.names:
            return schema.key(name)
        if schema.entries is not None:
            return schema.entries
        schema = SCHEMAS.get(schema.base) if schema.base else None
    return None


def join_path(schema_id: str, name: str) -> str:
    """The id of the table ``name`` inside the table ``schema_id``."""
    return f"{schema_id}{name}" if schema_id == "" or schema_id.endswith(":") else f"{schema_id}.{name}"
