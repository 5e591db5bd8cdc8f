"""Parameter tables: one frozen dataclass per family, the single source of every parameter.

A table is a dataclass whose fields are declared with :func:`param` (default, description, unit, range or
choices, and BF05's value where it differs). From it come: the checked values (``Table.from_dict``: type,
range, choices and the family's cross-checks, every error naming the key and what is allowed), the
``--set key=value`` parser (:func:`parse_setting`), the JSON schema of the workflow's config blocks
(:func:`json_schema`), the rows of ``dustsph params`` and of the generated docs (:func:`describe`).
Families: :class:`dustsph.config.Physics`, the set-up tables of :mod:`dustsph.setups`, the reduction grid
:class:`dustsph.analysis.grid.GridSpec`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing

__all__ = ["Table", "describe", "json_schema", "param", "parse_setting", "show"]


def param(
    default,
    doc: str,
    *,
    unit: str = "-",
    choices: tuple | None = None,
    gt=None,
    ge=None,
    lt=None,
    le=None,
    bf05=None,
    nullable: bool = False,
):
    """A table field: ``default``, a description ``doc`` and its ``unit``; allowed values by ``choices`` or
    the bounds ``gt``/``ge``/``lt``/``le``; ``bf05``: BF05's value or choice where the default differs;
    ``nullable``: None is allowed (meaning "from the data")."""
    meta = {
        "doc": doc,
        "unit": unit,
        "choices": tuple(choices) if choices else None,
        "gt": gt,
        "ge": ge,
        "lt": lt,
        "le": le,
        "bf05": bf05,
        "nullable": nullable,
    }
    return dataclasses.field(default=default, metadata=meta)


def _kind(f: dataclasses.Field) -> type:
    """The Python type of a field from its annotation (bool, int, float, str or tuple)."""
    t = f.type if not isinstance(f.type, str) else eval(f.type, vars(typing), {})  # noqa: S307 - our annotations
    origin = typing.get_origin(t)
    if origin in (typing.Union, types.UnionType):
        t = next(a for a in typing.get_args(t) if a is not type(None))
        origin = typing.get_origin(t)
    return tuple if origin is tuple or t is tuple else t


def _allowed(f: dataclasses.Field) -> str:
    """What a field allows, in words ('one of M4, M6', '> 0', 'a number', ...)."""
    m = f.metadata
    if m["choices"]:
        return "one of " + ", ".join(map(str, m["choices"]))
    bounds = [
        f"{op} {m[k]:g}"
        for k, op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
        if m[k] is not None
    ]
    kind = _kind(f)
    what = {
        bool: "true or false",
        int: "an integer",
        float: "a number",
        str: "a text",
        tuple: "three numbers",
    }.get(kind, kind.__name__)
    return what + (" " + " and ".join(bounds) if bounds else "")


def _convert(f: dataclasses.Field, value, where: str):
    """``value`` as the field's type, checked against its choices and bounds; ValueError naming the key."""
    kind = _kind(f)
    m = f.metadata
    key = f"{where}{f.name}"
    bad = ValueError(f"{key} = {value!r} is not allowed: expected {_allowed(f)}")
    if value is None and m["nullable"]:
        return None
    if kind is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if kind is str:
        if not isinstance(value, str):
            raise bad
        if m["choices"] and value not in m["choices"]:
            raise bad
        return value
    if kind is tuple:
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != len(f.default):
            raise bad
        out = tuple(_convert_number(float, v, bad) for v in value)
        if any(not _in_bounds(v, m) for v in out):
            raise bad
        return out
    out = _convert_number(kind, value, bad)
    if m["choices"] and out not in m["choices"]:
        raise bad
    if not _in_bounds(out, m):
        raise bad
    return out


def _convert_number(kind, value, bad):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise bad
    if kind is int:
        if isinstance(value, float) and not value.is_integer():
            raise bad
        return int(value)
    if not math.isfinite(value):
        raise bad
    return float(value)


def show(value) -> str:
    """A value as written in a config or on the command line (true/false, numbers, text)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _in_bounds(v, m) -> bool:
    return (
        (m["gt"] is None or v > m["gt"])
        and (m["ge"] is None or v >= m["ge"])
        and (m["lt"] is None or v < m["lt"])
        and (m["le"] is None or v <= m["le"])
    )


class Table:
    """Mixin of the parameter dataclasses: construction from a dict with checks, and back."""

    #: prefix of the keys in error messages by default
    WHERE = ""

    @classmethod
    def from_dict(cls, values: dict | None = None, where: str | None = None):
        """The checked table of ``values`` (missing keys take their defaults). Raises ValueError naming
        an unknown key (with the allowed ones), a value of the wrong type or out of range (with what is
        allowed), or a failed cross-check of the family (``check``)."""
        where = cls.WHERE if where is None else where
        values = dict(values or {})
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ValueError(f"unknown parameter {where}{unknown[0]}; allowed: {', '.join(names)}")
        kw = {f.name: _convert(f, values[f.name], where) for f in dataclasses.fields(cls) if f.name in values}
        obj = cls(**kw)
        obj.check(where)
        return obj

    def check(self, where: str = "") -> None:
        """Cross-checks of the family (one key against another); raises ValueError naming the keys (with
        the prefix ``where``)."""

    def to_dict(self) -> dict:
        """The values as a JSON-friendly dict (tuples as lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    def replace(self, **changes):
        """A checked copy with ``changes``."""
        return type(self).from_dict({**self.to_dict(), **changes})


def field_of(cls, name: str) -> dataclasses.Field:
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f
    raise KeyError(name)


def parse_setting(cls, key: str, text: str):
    """The value of ``--set key=text`` for a field of ``cls``, converted and checked; ValueError naming the
    key and what it allows."""
    f = field_of(cls, key)
    kind = _kind(f)
    s = str(text).strip()
    try:
        if f.metadata["nullable"] and s.lower() in ("none", "null", ""):
            value = None
        elif kind is bool:
            low = s.lower()
            if low not in ("1", "true", "on", "yes", "0", "false", "off", "no"):
                raise ValueError
            value = low in ("1", "true", "on", "yes")
        elif kind is int:
            v = float(s)
            if not v.is_integer():
                raise ValueError
            value = int(v)
        elif kind is float:
            value = float(s)
        elif kind is tuple:
            items = json.loads(s) if s.startswith("[") else s.split(",")
            value = tuple(float(x) for x in items)
        else:
            value = s
    except (ValueError, TypeError, json.JSONDecodeError):
        raise ValueError(f"--set {key}={text!r}: expected {_allowed(f)}") from None
    try:
        return _convert(f, value, "")
    except ValueError:
        raise ValueError(f"--set {key}={text!r} is not allowed: expected {_allowed(f)}") from None


def json_schema(cls, defaults: dict | None = None) -> dict:
    """The JSON schema (draft 2020-12) of a config block holding the table's keys: type, range, choices,
    description with unit, default (``defaults`` override the table's), no unknown keys."""
    props = {}
    for f in dataclasses.fields(cls):
        m = f.metadata
        kind = _kind(f)
        default = (defaults or {}).get(f.name, f.default)
        node: dict = {
            "description": f"{m['doc']} [{m['unit']}]"
            + (f" (BF05: {show(m['bf05'])})" if m["bf05"] is not None else "")
        }
        if kind is tuple:
            node.update(
                type="array",
                minItems=len(f.default),
                maxItems=len(f.default),
                items=_bounds_schema({"type": "number"}, m),
            )
            default = list(default)
        else:
            node["type"] = {bool: "boolean", int: "integer", float: "number", str: "string"}[kind]
            if m["choices"]:
                node["enum"] = list(m["choices"])
            _bounds_schema(node, m)
        if m["nullable"]:
            node["type"] = [node["type"], "null"]
        node["default"] = default
        props[f.name] = node
    return {"type": "object", "additionalProperties": False, "default": {}, "properties": props}


def _bounds_schema(node: dict, m) -> dict:
    for k, key in (
        ("gt", "exclusiveMinimum"),
        ("ge", "minimum"),
        ("lt", "exclusiveMaximum"),
        ("le", "maximum"),
    ):
        if m[k] is not None:
            node[key] = m[k]
    return node


def describe(cls) -> list[dict]:
    """One row per field: name, default, unit, allowed values, description, BF05's value (text, or None)."""
    return [
        {
            "name": f.name,
            "default": f.default,
            "unit": f.metadata["unit"],
            "allowed": _allowed(f),
            "doc": f.metadata["doc"],
            "bf05": None if f.metadata["bf05"] is None else show(f.metadata["bf05"]),
        }
        for f in dataclasses.fields(cls)
    ]
