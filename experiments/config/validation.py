"""Checking a parsed file against its schema, with one-line messages that name the key.

msgspec reports the first problem as ``"<what> - at `$.plant.m2`"``; this module
turns that into the project's form (``plant.m2 must be > 0, got -0.5``), looks the
offending value up in the data, and, for a misspelt key or choice, suggests the
closest valid one from the schema itself.
"""

from __future__ import annotations

import difflib
import json
import math
import re
from typing import Any

import msgspec
from msgspec import inspect as schema_types

from ptlum.errors import UsageError

from .schema import PATTERN_RULES

__all__ = ["convert", "first_non_finite"]

_LOCATED = re.compile(r"^(?P<what>.*) - at `\$(?P<path>[^`]*)`$", re.S)
_STEP = re.compile(r"\.([^.\[]+)|\[(\d+|\.\.\.)\]")


def first_non_finite(value, path: tuple = ()) -> tuple[str, float] | None:
    """The first (key path, value) of a non-finite number in a parsed file, or None.

    TOML spells ``nan`` and ``inf``; no key of a ptlum config takes them, so they are
    refused in one place, before the schema (whose ranges would let ``inf`` through).

    Examples
    --------
    >>> first_non_finite({"plant": {"m1": 1.0, "m2": float("nan")}})
    ('plant.m2', nan)
    """
    if isinstance(value, float) and not math.isfinite(value):
        return _display(list(path)), value
    if isinstance(value, dict):
        items = [((*path, str(k)), v) for k, v in value.items()]
    elif isinstance(value, list | tuple):
        items = [((*path, i), v) for i, v in enumerate(value)]
    else:
        return None
    for key, item in items:
        found = first_non_finite(item, key)
        if found is not None:
            return found
    return None


def _steps(path: str, root: type) -> list[str | int]:
    """The keys along msgspec's path; a key with dots in it (``vary."plant.m2"``) is
    found by matching the schema's own field names."""
    tokens = [name if name else (int(index) if index.isdigit() else index)
              for name, index in _STEP.findall(path)]
    steps: list[str | int] = []
    info = _unwrap(schema_types.type_info(root))
    i = 0
    while i < len(tokens):
        token = tokens[i]
        if isinstance(info, schema_types.StructType) and isinstance(token, str):
            names = {f.encode_name: f for f in info.fields}
            for j in range(len(tokens), i, -1):
                joined = tokens[i:j]
                if all(isinstance(t, str) for t in joined) and ".".join(joined) in names:
                    token, i = ".".join(joined), j
                    info = _unwrap(names[token].type)
                    break
            else:
                i, info = i + 1, None
        else:
            i += 1
            info = _item_type(info, token)
        steps.append(token)
    return steps


def _display(steps: list[str | int]) -> str:
    """A key path as TOML writes it: ``vary."plant.m2".relative``, ``task.q0[1]``."""
    text = ""
    for step in steps:
        if isinstance(step, int):
            text += f"[{step}]"
        else:
            bare = step and all(c.isalnum() or c in "_-" for c in step)
            name = step if bare else json.dumps(step)
            text += f".{name}" if text else name
    return text


def _lookup(data, steps):
    for step in steps:
        try:
            data = data[step]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def _unwrap(info):
    """The struct or literal inside an optional or an annotation."""
    if isinstance(info, schema_types.Metadata):
        return _unwrap(info.type)
    if isinstance(info, schema_types.UnionType):
        inner = [t for t in info.types if not isinstance(t, schema_types.NoneType)]
        if len(inner) == 1:
            return _unwrap(inner[0])
    return info


def _item_type(info, step):
    if isinstance(info, schema_types.ListType):
        return _unwrap(info.item_type)
    if isinstance(info, schema_types.TupleType) and isinstance(step, int) \
            and step < len(info.item_types):
        return _unwrap(info.item_types[step])
    return None


def _type_at(root: type, steps: list[str | int]):
    info = _unwrap(schema_types.type_info(root))
    for step in steps:
        if isinstance(info, schema_types.StructType) and isinstance(step, str):
            match = [f for f in info.fields if f.encode_name == step]
            info = _unwrap(match[0].type) if match else None
        else:
            info = _item_type(info, step)
        if info is None:
            return None
    return info


def _closest(word: str, choices) -> str:
    choices = [str(c) for c in choices]
    match = difflib.get_close_matches(str(word), choices, n=1, cutoff=0.6)
    return f"; did you mean {match[0]!r}?" if match else ""


def _describe_type(kind: str) -> str:
    return {"float": "a number", "int": "an integer", "str": "a string", "bool": "true or false",
            "object": "a table", "array": "a list"}.get(kind, kind)


def _message(what: str, where: str, value, root: type, steps) -> str:
    got = f", got {value!r}" if value is not None else ""
    if m := re.match(r"Object contains unknown field `(.*)`", what, re.S):
        key = m.group(1)
        info = _type_at(root, steps)
        valid = [f.encode_name for f in info.fields] if isinstance(
            info, schema_types.StructType) else []
        close = difflib.get_close_matches(key, valid, n=1, cutoff=0.6)
        hint = f"; did you mean {_display([*steps, close[0]])}?" if close else ""
        return f"unknown key {_display([*steps, key])}{hint} (valid: {', '.join(valid)})"
    if m := re.match(r"Object missing required field `(.*)`", what, re.S):
        return f"missing key {_display([*steps, m.group(1)])}"
    if what.startswith("Invalid enum value"):
        info = _type_at(root, steps)
        choices = list(info.values) if isinstance(info, schema_types.LiteralType) else []
        hint = _closest(value, choices) if value is not None else ""
        return f"{where} must be one of {', '.join(map(repr, sorted(choices)))}{got}{hint}"
    if m := re.match(r"Expected `(\w+)` (>=|>|<=|<) (\S+)", what):
        bound = float(m.group(3))
        shown = f"{bound:g}" if bound != int(bound) or abs(bound) >= 1e6 else str(int(bound))
        return f"{where} must be {m.group(2)} {shown}{got}"
    if m := re.match(r"Expected `(\w+)` of length (\d+), got (\d+)", what):
        return f"{where} must be a list of {m.group(2)} numbers{got}"
    if re.match(r"Expected `str` of length >= 1", what):
        return f"{where} must be a non-empty string{got}"
    if m := re.match(r"Expected `([\w |]+)`(?: matching regex '(.*)')?", what, re.S):
        kinds = [k for k in m.group(1).split(" | ") if k != "null"]
        kind = " or ".join(_describe_type(k) for k in kinds)
        # msgspec quotes the pattern as repr() would: compare it in that form.
        rules = {repr(pattern)[1:-1]: text for pattern, text in PATTERN_RULES.items()}
        rule = f" ({rules.get(m.group(2), 'matching ' + str(m.group(2)))})" \
            if m.group(2) else ""
        return f"{where} must be {kind}{rule}{got}"
    # A rule of a table's __post_init__: the file-wide rules name their keys themselves.
    return f"{where}: {what}" if steps else what


def convert(data: Any, kind: type, what: str = "config"):
    """``data`` (as :mod:`tomllib` parsed it) as an instance of the schema ``kind``.

    Parameters
    ----------
    data : Any
    kind : type
        A struct of :mod:`~ptlum.experiments.config.schema`.
    what : str, default "config"
        What the data is, for a message about the whole file.

    Returns
    -------
    kind

    Raises
    ------
    UsageError
        One line naming the first bad key, the rule it breaks and its value; a
        misspelt key or choice suggests the closest valid one.

    Examples
    --------
    >>> from ptlum.experiments.config.schema import ControllerSection
    >>> convert({"mu": 0.2, "phi": -1.0, "eps": 1.3, "zeta": 0.01}, ControllerSection)
    Traceback (most recent call last):
    ...
    ptlum.errors.UsageError: phi must be > 0, got -1.0
    """
    if not isinstance(data, dict):
        raise UsageError(f"a {what} must be a table, got {type(data).__name__}")
    bad = first_non_finite(data)
    if bad is not None:
        raise UsageError(f"{bad[0]} must be a finite number, got {bad[1]!r}")
    try:
        return msgspec.convert(data, kind, strict=True)
    except msgspec.ValidationError as exc:
        text = str(exc)
        match = _LOCATED.match(text) or _LOCATED.match(f"{text} - at `$`")
        steps = _steps(match.group("path"), kind)
        where = _display(steps) or what
        value = _lookup(data, steps)
        if isinstance(value, dict | list) and not match.group("what").startswith("Expected `"):
            value = None
        raise UsageError(_message(match.group("what"), where, value, kind, steps)) from None
