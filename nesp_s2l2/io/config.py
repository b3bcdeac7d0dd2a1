"""Typed configs: a pydantic schema + a YAML file + ``key.sub=value`` overrides → an instance.

The one config system of the project (experiments, datasets, sweeps). A schema is a
:class:`Schema` (a pydantic model: unknown keys are refused, floats must be finite, every
field's type and constraints are checked by pydantic); YAML is read with YAML 1.2 floats
(``1e-2`` is the float 0.01, unlike plain PyYAML); overrides are dotted keys with YAML
values, list items indexed as ``cameras.groups[0].count=3``.

Every error is a :class:`ConfigError` of one line that names the source, the full key path
and the bad value::

    configs/x.yaml: train.lr: expected float, got 'abc'
    configs/x.yaml: unknown key 'model.widht' (known keys under model: depth, head, ...)
    configs/x.yaml:3: malformed YAML: did not find expected ',' or ']' (while parsing a
        flow sequence from line 2)
    configs/x.yaml + command-line overrides: objects[0].radius: must be > 0, got -1.0

Semantics: a YAML section merges into the schema's defaults; a list or a mapping of entries
replaces the default as a whole; a ``null`` section, list or mapping means "the default".
Fields declared with ``Field(exclude=True)`` (e.g. ``source``) are set by code, never by
YAML, and are left out of the written YAML. Plain dataclass schemas (with ``NOT_A_KEY``
fields) are checked the same way, through pydantic's ``TypeAdapter``.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import os
import re
import typing
from collections.abc import Callable, Sequence
from dataclasses import is_dataclass
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, TypeAdapter, ValidationError, model_validator
from pydantic_core import PydanticCustomError

__all__ = [
    "ConfigError",
    "ConfigFileNotFound",
    "Schema",
    "config_problem",
    "NOT_A_KEY",
    "OVERRIDES_SOURCE",
    "read_yaml",
    "BASE_KEY",
    "read_layered",
    "apply_dotlist",
    "build",
    "load",
    "to_plain",
    "config_yaml",
]

T = TypeVar("T")

# Field metadata of a plain dataclass schema's field that code fills in: not a YAML key.
NOT_A_KEY = {"config_key": False}

OVERRIDES_SOURCE = "command-line overrides"


class ConfigError(ValueError):
    """A config problem; the one-line message names the file (or command line) and the key."""


class ConfigFileNotFound(ConfigError, FileNotFoundError):
    """The config file does not exist (also a ``FileNotFoundError``)."""


def config_problem(key: str, why: str) -> PydanticCustomError:
    """The error a schema's validator raises for a bad value of its field ``key``: the
    one-line message becomes ``<source>: <section path>.<key>: <why>``."""
    return PydanticCustomError("config", why, {"key": key})


class Schema(BaseModel):
    """Base of every config section: unknown keys are errors listing the known keys, floats
    are finite, a ``null`` section, list or mapping keeps the field's default."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, coerce_numbers_to_str=True)

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        fields = {k: f for k, f in cls.model_fields.items() if not f.exclude}
        for key in data:
            if key not in fields:
                known = ", ".join(sorted(fields))
                raise PydanticCustomError(
                    "unknown_key", "unknown key", {"key": key, "known": known}
                )
        return {
            k: v
            for k, v in data.items()
            if v is not None or not _is_container(fields[k].annotation)
        }


def _is_container(annotation: Any) -> bool:
    """A section, list or mapping field (``null`` keeps its default)."""
    section = isinstance(annotation, type) and issubclass(annotation, BaseModel)
    return typing.get_origin(annotation) in (list, dict) or section or is_dataclass(annotation)


# ------------------------------------------------------------------ reading YAML
class _Loader(yaml.CSafeLoader if hasattr(yaml, "CSafeLoader") else yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 floats (``1e-2``, ``.5``; PyYAML alone reads YAML 1.1)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?|[-+]?(?:[0-9][0-9_]*)"
        r"(?:[eE][-+]?[0-9]+)|\.[0-9_]+(?:[eE][-+][0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
    ),
    list("-+0123456789."),
)


def _yaml_value(text: str, where: str) -> Any:
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark, context = getattr(exc, "problem_mark", None), getattr(exc, "context", None)
        where += f":{mark.line + 1}" if mark is not None else ""
        what = getattr(exc, "problem", None) or str(exc).replace("\n", " ")
        if context:
            cmark = getattr(exc, "context_mark", None)
            what += f" ({context}" + (f" from line {cmark.line + 1})" if cmark else ")")
        raise ConfigError(f"{where}: malformed YAML: {what}") from None


def read_yaml(path: str | os.PathLike) -> dict[str, Any]:
    """A YAML file's top-level mapping as plain data (empty file: ``{}``).

    Raises :class:`ConfigError` naming the file (and the line of a YAML syntax error).
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigFileNotFound(f"{path}: config file not found")
    loaded = _yaml_value(path.read_text(), str(path))
    if not isinstance(loaded, dict | None):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return loaded or {}


#: The key of a preset that names the file it builds on (resolved next to the preset).
BASE_KEY = "base"


def read_layered(path: str | os.PathLike, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """:func:`read_yaml`, with presets: a file whose top-level ``base: other.yaml`` names
    another config (a path relative to this file's folder) is that file's values with this
    file's keys merged over them (mappings key by key, anything else replaced), recursively.
    A preset then says only what it changes, and cannot drift from what it builds on.

    Raises :class:`ConfigError` naming the file for a missing base, a base that is not a
    string, and a cycle.
    """
    path = Path(path)
    values = read_yaml(path)
    if BASE_KEY not in values:
        return values
    base = values.pop(BASE_KEY)
    if not isinstance(base, str) or not base:
        raise ConfigError(f"{path}: {BASE_KEY}: expected the path of a config file, got {base!r}")
    base_path = (path.parent / base).resolve()
    chain = (*_seen, path.resolve())
    if base_path in chain:
        loop = " -> ".join(str(p) for p in (*chain, base_path))
        raise ConfigError(f"{path}: {BASE_KEY}: {base!r} makes a cycle ({loop})")
    if not base_path.is_file():
        raise ConfigFileNotFound(f"{path}: {BASE_KEY}: {base!r} not found (looked at {base_path})")
    return _merged(read_layered(base_path, chain), values)


# ------------------------------------------------------------------ overrides
def _merged(old: Any, new: Any) -> Any:
    if isinstance(old, dict) and isinstance(new, dict):
        return {**old, **{k: _merged(old.get(k), v) for k, v in new.items()}}
    return new


def apply_dotlist(
    values: dict[str, Any], overrides: Sequence[str], source: str = "command line"
) -> dict[str, Any]:
    """A copy of the plain mapping ``values`` with ``key.sub=value`` overrides applied.

    Values are YAML (``1e-2`` is a float, ``null`` is None, ``[1, 2]`` a list); a mapping
    value merges into the section, anything else replaces. Keys may index lists
    (``cameras.groups[0].count=3``). Unknown keys are caught by :func:`build`.
    """
    out: dict[str, Any] = copy.deepcopy(values)
    for item in overrides:
        key, sep, text = (s.strip() for s in item.partition("="))
        if not sep:
            raise ConfigError(f"{source}: override {item!r} is not of the form key.sub=value")
        if not re.fullmatch(r"[^.\[\]]+(?:\.[^.\[\]]+|\[\d+\])*", key):
            raise ConfigError(f"{source}: override {item!r}: empty or malformed key")
        *parents, last = [
            int(t[1:-1]) if t[0] == "[" else t for t in re.findall(r"[^.\[\]]+|\[\d+\]", key)
        ]
        value = _yaml_value(text, f"{source}: override {item!r}") if text else ""
        node: Any = out
        for token in parents:
            node = _item(node, token, item, source, create=True)
        node[last] = _merged(_item(node, last, item, source, create=False), value)
    return out


def _item(node: Any, token: str | int, item: str, source: str, create: bool) -> Any:
    """``node[token]`` for an override's key: a list item must exist; a missing (or plain)
    mapping entry on the way becomes an empty mapping."""
    if isinstance(token, int) != isinstance(node, list) or not isinstance(node, list | dict):
        raise ConfigError(f"{source}: override {item!r}: {token!r} does not index {node!r}")
    if isinstance(node, list):
        if not 0 <= token < len(node):
            raise ConfigError(f"{source}: override {item!r}: no item [{token}] in {node!r}")
        return node[token]
    if create and not isinstance(node.get(token), list | dict):
        node[token] = {}
    return node.get(token)


# ------------------------------------------------------------------ checking
# How pydantic's error types read in a message (``{...}``: the error's context; a type error
# is found by its type's name: ``int_parsing`` reads as ``int``).
_MESSAGES = {
    "missing": "missing (required)",
    "greater_than": "must be > {gt}",
    "greater_than_equal": "must be >= {ge}",
    "less_than": "must be < {lt}",
    "less_than_equal": "must be <= {le}",
    "literal_error": "expected one of {expected}",
    "finite_number": "expected a finite number",
    "too_short": "expected at least {min_length} items",
    "too_long": "expected at most {max_length} items",
    "union_tag_invalid": "unknown {discriminator} {tag!r} (known: {expected_tags})",
    "int": "expected int",
    "float": "expected float",
    "bool": "expected bool",
    "string": "expected str",
    "list": "expected a list",
    "dict": "expected a mapping",
    "model": "expected a mapping",
    "dataclass": "expected a mapping",
}


def _error_line(exc: ValidationError, values: Any, source: str) -> str:
    """pydantic's error as one line: source, full key path, what is wrong, the bad value."""
    errors = exc.errors(include_url=False)  # each member of a union adds one: prefer one
    err = next((e for e in errors if not e["type"].endswith("_type")), errors[0])  # that fits
    kind, ctx, path, node = err["type"], err.get("ctx") or {}, "", values
    for part in err["loc"]:  # the keys found in the data (union tags, validators are not)
        if part in node if isinstance(node, dict) else isinstance(part, int) and part < len(node):
            path, node = path + (f"[{part}]" if isinstance(part, int) else f".{part}"), node[part]
    last = err["loc"][-1] if kind == "missing" else ctx.get("discriminator", "").strip("'")
    section, path = path[1:] or "the top level", path + f".{ctx.get('key') or last}".rstrip(".")
    if kind in ("unknown_key", "extra_forbidden", "unexpected_keyword_argument"):
        known = f" (known keys under {section}: {ctx['known']})" if "known" in ctx else ""
        return f"{source}: unknown key {path[1:]!r}{known}"
    typed = kind.endswith(("_type", "_parsing", "_from_float"))
    template = _MESSAGES.get(kind.split("_")[0] if typed else kind)
    what = err["msg"].removeprefix("Value error, ")
    what = template.format(**{**ctx, "discriminator": last}) if template else what
    if template and kind not in ("missing", "union_tag_invalid"):
        what += f", got {err.get('input')!r}"
    sep = "" if what.startswith("[") else ": "  # "data.bands_nm[1] = 0.6: ..."
    return f"{source}: {path[1:] or 'top level'}{sep}{what}"


def _nulls_to_defaults(tp: Any, value: Any) -> Any:
    """For a plain dataclass schema: ``value`` with every null section, list or mapping left
    out (its default) and every null entry of a mapping of sections an empty section."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if is_dataclass(tp) and isinstance(value, dict):
        hints = typing.get_type_hints(tp)
        kept = {k: v for k, v in value.items() if v is not None or not _is_container(hints.get(k))}
        return {k: _nulls_to_defaults(hints.get(k), v) for k, v in kept.items()}
    if origin is dict and isinstance(value, dict):
        empty = {} if is_dataclass(args[1]) else None
        return {k: _nulls_to_defaults(args[1], empty if v is None else v) for k, v in value.items()}
    if origin is list and isinstance(value, list):
        return [_nulls_to_defaults(args[0], v) for v in value]
    return value


def _strict_dataclasses(tp: Any) -> None:
    """Give every plain dataclass reachable from ``tp`` pydantic's config of :class:`Schema`
    (unknown keys refused, finite floats)."""
    if dataclasses.is_dataclass(tp) and "__pydantic_config__" not in vars(tp):
        tp.__pydantic_config__ = ConfigDict(extra="forbid", allow_inf_nan=False)
        for hint in typing.get_type_hints(tp).values():
            _strict_dataclasses(hint)
    for arg in typing.get_args(tp):
        _strict_dataclasses(arg)


@functools.cache
def _adapter(schema: type) -> TypeAdapter:
    _strict_dataclasses(schema)
    return TypeAdapter(schema)


def build(schema: type[T], values: Any, source: str, context: dict | None = None) -> T:
    """Check ``values`` (plain data, as read from YAML) against ``schema`` (a :class:`Schema`
    or a plain dataclass) and return the typed instance; :class:`ConfigError` names
    ``source``, the key and the bad value. ``context`` reaches the schema's validators."""
    if dataclasses.is_dataclass(schema) and isinstance(values, dict):
        for f in dataclasses.fields(schema):
            if f.name in values and not f.metadata.get("config_key", True):
                raise ConfigError(f"{source}: unknown key {f.name!r}")
        values = _nulls_to_defaults(schema, values)
    try:
        return _adapter(schema).validate_python({} if values is None else values, context=context)
    except ValidationError as exc:
        raise ConfigError(_error_line(exc, values, source)) from None


def load(
    path: str | os.PathLike,
    overrides: Sequence[str] | None,
    parse: Callable[[dict[str, Any], str], T],
) -> T:
    """Read ``path`` (with its ``base`` chain, :func:`read_layered`), apply ``overrides``, and
    ``parse(values, source)`` into a config.

    Errors are blamed on "<path> + command-line overrides" when the overrides bring them
    in, else on the file (parsed alone once the overridden config has failed).
    """
    values = read_layered(path)
    if not overrides:
        return parse(values, str(path))
    source = f"{path} + {OVERRIDES_SOURCE}"
    try:
        return parse(apply_dotlist(values, overrides, source), source)
    except ConfigError:
        parse(values, str(path))  # raises if the file itself is bad
        raise


def to_plain(config: Any) -> Any:
    """A config (schema or dataclass) as plain data (dicts, lists, scalars), without the
    fields code fills in; plain data is returned as it is."""
    if isinstance(config, BaseModel):
        return config.model_dump(mode="json")
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        skip = [f.name for f in dataclasses.fields(config) if not f.metadata.get("config_key", 1)]
        return {k: v for k, v in dataclasses.asdict(config).items() if k not in skip}
    return config


def config_yaml(config: Any) -> str:
    """A config (schema, dataclass or plain data) as YAML, keys in schema order;
    :func:`read_yaml` and :func:`build` read it back into the same config."""
    return yaml.safe_dump(to_plain(config), sort_keys=False)
