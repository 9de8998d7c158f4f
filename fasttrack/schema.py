"""Strict YAML settings: the loader of every settings section, driven by the dataclass fields.

This module is the ground of the settings: it imports nothing from the stages. A stage declares its
section as frozen dataclasses (``fasttrack.motion.settings.DataSettings``,
``fasttrack.models.settings.ModelSettings`` and so on, each field with :func:`bounded` where it has
bounds), and :mod:`fasttrack.config` puts the sections together into the root ``Config``. The
loader is one general mechanism:

* unknown keys are errors, with a suggestion (``did you mean 'particles'?``);
* values are checked against the field's type (``int``, ``float``, ``bool``,
  ``str``, ``Path``, ``Optional[T]``, ``tuple[T, ...]``, ``list[T]``,
  ``Literal[...]`` and nested dataclasses);
* ``field(metadata={"ge": 0, "le": 1})`` bounds are checked, and the bounds of
  :data:`EXTRA_BOUNDS` on fields of other sections;
* every number must be finite (``.inf`` and ``.nan`` are refused);
* a key given twice in one mapping is an error naming both lines (YAML itself keeps the last);
* ``Path`` values resolve relative to the config file's folder;
* a field with ``metadata={"derived": True}`` (``init=False``) is resolved from the others after
  loading: it is no key of the YAML, and :func:`to_dict` leaves it out.

Every error is a :class:`~fasttrack.errors.InputError` whose one-line message
names the file, the key path and what is allowed, e.g.
``configs/x.yaml: tracker.particels: unknown key (did you mean 'particles'?)``.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import os
import types
import typing
from dataclasses import field
from pathlib import Path
from typing import Any, Literal, Union

import yaml

from .errors import InputError


def bounded(default, ge=None, le=None, gt=None, lt=None, doc: str = ""):
    """A dataclass field with a default and numeric bounds checked on load."""
    meta = {k: v for k, v in dict(ge=ge, le=le, gt=gt, lt=lt, doc=doc).items() if v is not None and v != ""}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: type(default)(default), metadata=meta)
    return field(default=default, metadata=meta)


#: bounds checked on load for fields whose section class is owned elsewhere: (class, field) → bounds
#: (image sides of at least 16 px: a smaller image holds no person to track; at most 16384 px)
EXTRA_BOUNDS = {
    ("StudioSettings", "image_size"): {"ge": 16, "le": 16384},
}


# ----------------------------------------------------------------------------------------------
# generic loader
# ----------------------------------------------------------------------------------------------

def _type_name(tp) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        null = " or null" if type(None) in typing.get_args(tp) else ""
        return " or ".join(_type_name(a) for a in args) + null
    if origin in (list, tuple):
        args = typing.get_args(tp)
        return f"a list of {_type_name(args[0])}" if args else "a list"
    if origin is dict:
        return "a mapping"
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    if tp is Path:
        return "a path"
    return {int: "an integer", float: "a number", bool: "true or false", str: "a string"}.get(tp, str(tp))


def _fail(file, keypath, msg):
    where = keypath or "(top level)"
    raise InputError(f"{file}: {where}: {msg}")


def _convert(value, tp, file, keypath, base: Path):
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if origin in (Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        non_none = [a for a in args if a is not type(None)]
        errors = []
        for a in non_none:
            try:
                return _convert(value, a, file, keypath, base)
            except InputError as e:  # try the next alternative
                errors.append(e)
        _fail(file, keypath, f"expected {_type_name(tp)}, got {value!r}")
    if origin is Literal:
        allowed = typing.get_args(tp)
        if value not in allowed:
            close = difflib.get_close_matches(str(value), [str(a) for a in allowed], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            _fail(file, keypath, f"{value!r} is not allowed; expected {_type_name(tp)}{hint}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            _fail(file, keypath, f"expected {_type_name(tp)}, got {value!r}")
        args = typing.get_args(tp)
        item_tp = args[0] if args else Any
        if origin is tuple and len(args) >= 2 and args[1] is not Ellipsis:
            if len(value) != len(args):
                _fail(file, keypath, f"expected a list of {len(args)} items, got {len(value)}")
            return tuple(_convert(v, a, file, f"{keypath}[{i}]", base) for i, (v, a) in enumerate(zip(value, args)))
        out = [_convert(v, item_tp, file, f"{keypath}[{i}]", base) for i, v in enumerate(value)]
        return tuple(out)  # frozen settings hold tuples
    if origin is dict:
        if not isinstance(value, dict):
            _fail(file, keypath, f"expected a mapping, got {value!r}")
        kt, vt = typing.get_args(tp) or (Any, Any)
        return {_convert(k, kt, file, keypath, base): _convert(v, vt, file, f"{keypath}.{k}", base)
                for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, file, keypath, base)
    if tp is bool:
        if not isinstance(value, bool):
            _fail(file, keypath, f"expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            _fail(file, keypath, f"expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            # YAML 1.1 reads 1e-3 as a string; accept numeric strings written in exponent form
            if isinstance(value, str):
                try:
                    return float(value)
                except ValueError:
                    pass
            _fail(file, keypath, f"expected a number, got {value!r}")
        if not math.isfinite(float(value)):
            _fail(file, keypath, f"expected a finite number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            _fail(file, keypath, f"expected a string, got {value!r}")
        return value
    if tp is Path:
        if not isinstance(value, str):
            _fail(file, keypath, f"expected a path, got {value!r}")
        p = Path(value).expanduser()
        return Path(os.path.normpath(p if p.is_absolute() else (base / p)))
    raise TypeError(f"unsupported settings type {tp!r} at {keypath}")


def _check_bounds(value, meta, file, keypath):
    if value is None or not isinstance(value, (int, float)) or isinstance(value, bool):
        return
    for key, op, word in (("ge", lambda a, b: a >= b, ">="), ("gt", lambda a, b: a > b, ">"),
                          ("le", lambda a, b: a <= b, "<="), ("lt", lambda a, b: a < b, "<")):
        if key in meta and not op(value, meta[key]):
            _fail(file, keypath, f"{value!r} is out of range; must be {word} {meta[key]}")


def _build(cls, data, file, keypath, base: Path):
    if data is None:
        data = {}
    if not isinstance(data, dict):
        _fail(file, keypath, f"expected a mapping, got {data!r}")
    # a section may name presets of defaults (ModelSettings.recipe): filled in before the checks,
    # the keys given explicitly kept on the object (``given()``) for later merges
    presets = getattr(cls, "apply_presets", None)
    given = dict(data)
    if presets is not None:
        data = presets(data)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    kwargs = {}
    for key, value in data.items():
        kp = f"{keypath}.{key}" if keypath else str(key)
        if key not in fields:
            close = difflib.get_close_matches(str(key), list(fields), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f" (allowed: {', '.join(fields)})"
            _fail(file, kp, f"unknown key{hint}")
        f = fields[key]
        v = _convert(value, hints[key], file, kp, base)
        meta = {**f.metadata, **EXTRA_BOUNDS.get((cls.__name__, key), {})}
        _check_bounds(v, meta, file, kp)
        if isinstance(v, (tuple, list)):
            for i, item in enumerate(v):
                _check_bounds(item, meta, file, f"{kp}[{i}]")
        kwargs[key] = v
    for name, f in fields.items():
        if name not in kwargs and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            kp = f"{keypath}.{name}" if keypath else name
            _fail(file, kp, f"required key is missing ({_type_name(hints[name])})")
    try:
        obj = cls(**kwargs)
    except InputError:
        raise
    except (ValueError, TypeError) as e:  # __post_init__ cross-field checks
        _fail(file, keypath, str(e))
    if presets is not None:
        object.__setattr__(obj, "_given", given)
    return obj


def from_dict(cls, data: dict, file: str = "<dict>", base: Path | None = None, keypath: str = ""):
    """Build settings of type ``cls`` from a plain mapping with the strict rules above."""
    return _build(cls, data, file, keypath, Path(base) if base else Path.cwd())


def settings_fields(obj) -> tuple:
    """The dataclass fields of a settings object that its YAML holds (not the derived ones)."""
    return tuple(f for f in dataclasses.fields(obj) if not f.metadata.get("derived"))


def to_dict(obj) -> Any:
    """Plain YAML-able form of a settings tree (paths as strings, tuples as lists; no derived fields)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in settings_fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {str(k): to_dict(v) for k, v in obj.items()}
    if isinstance(obj, Path):
        return str(obj)
    return obj


class _DuplicateKey(yaml.YAMLError):
    """A key given twice in one YAML mapping (``first`` and ``second`` are 1-based lines)."""

    def __init__(self, key, first: int, second: int):
        super().__init__(f"duplicate key {key!r}")
        self.key, self.first, self.second = key, first, second


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping (YAML would keep the last)."""

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.get(key)
            except TypeError:
                continue
            if first is not None:
                raise _DuplicateKey(key, first, key_node.start_mark.line + 1)
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


def parse_yaml(text: str, where) -> Any:
    """YAML text → Python data with the strict rules (duplicate keys refused); one-line InputError."""
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except _DuplicateKey as e:
        raise InputError(f"{where}: line {e.second}: key {e.key!r} given twice (first at line {e.first}); "
                         f"keep one of them")
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where_ = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "syntax"
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise InputError(f"{where}: {where_}: invalid YAML ({problem})")


def read_text_file(path, what: str = "config") -> str:
    """The UTF-8 text of ``path``; a missing, unreadable or binary file is a one-line InputError."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such {what} file (check the path)")
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise InputError(f"{path}: cannot read the {what} file ({e.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: byte {e.start}: not a UTF-8 text file (a binary file?); give a YAML "
                         f"{what}") from None
    if "\x00" in text:
        raise InputError(f"{path}: byte {raw.index(0)}: NUL character (a binary file?); give a YAML {what}")
    return text


def read_yaml(path) -> dict:
    """Read a YAML mapping, turning a missing or binary file, a syntax error or a duplicate key into
    a one-line error."""
    path = Path(path)
    data = parse_yaml(read_text_file(path, "config"), path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise InputError(f"{path}: (top level): expected a mapping of sections, got {type(data).__name__}")
    return data


def merge(a: dict, b: dict) -> dict:
    """``a`` with the keys of ``b`` over it, mappings merged key by key (a partial section keeps the rest)."""
    out = dict(a)
    for k, v in b.items():
        out[k] = merge(out.get(k) or {}, v) if isinstance(v, dict) else v
    return out
