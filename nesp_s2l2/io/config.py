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
        known = [k for k, f in cls.model_fields.items() if not f.exclude]
        for key in data:
            if key not in known:
                raise PydanticCustomError(
                    "unknown_key", "unknown key", {"key": key, "known": ", ".join(sorted(known))}
                )
        return {k: v for k, v in data.items() if v is not None or not _is_container(cls, k)}


@functools.cache
def _container_fields(cls: type) -> frozenset[str]:
    hints = typing.get_type_hints(cls)
    return frozenset(
        k
        for k in cls.model_fields
        if typing.get_origin(hints[k]) in (list, dict)
        or (isinstance(hints[k], type) and issubclass(hints[k], BaseModel))
    )


def _is_container(cls: type, key: str) -> bool:
    return key in _container_fields(cls)


# ------------------------------------------------------------------ reading YAML
class _Loader(yaml.CSafeLoader if hasattr(yaml, "CSafeLoader") else yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 floats (``1e-2``, ``.5``), as OmegaConf reads them."""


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
def _error_line(exc: ValidationError, values: Any, source: str) -> str:
    """pydantic's first error as one line: source, full key path, what is wrong, the value."""
    errors = exc.errors(include_url=False)  # a union's members each add one: prefer the
    err = next((e for e in errors if not e["type"].endswith("_type")), errors[0])  # fitting
    path, node = "", values
    for i, part in enumerate(err["loc"]):  # union tags and validator names are not keys
        present = (isinstance(node, dict) and part in node) or (
            isinstance(node, list) and isinstance(part, int) and part < len(node)
        )
        if present or i == len(err["loc"]) - 1 and err["type"] == "missing":
            path += f"[{part}]" if isinstance(part, int) else f".{part}"
            node = node[part] if present else None
    ctx, kind, value = err.get("ctx") or {}, err["type"], err.get("input")
    section = path[1:] or "the top level"
    if "key" in ctx:
        path += f".{ctx['key']}"
    if kind == "unknown_key":
        known = f"known keys under {section}: {ctx['known']}"
        return f"{source}: unknown key {path[1:]!r} ({known})"
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):
        return f"{source}: unknown key {path[1:]!r}"
    expected = {"int": "int", "float": "float", "bool": "bool", "string": "str", "list": "a list"}
    words = {
        "config": err["msg"],
        "missing": "missing (required)",
        "greater_than": f"must be > {ctx.get('gt')}, got {value!r}",
        "greater_than_equal": f"must be >= {ctx.get('ge')}, got {value!r}",
        "less_than": f"must be < {ctx.get('lt')}, got {value!r}",
        "less_than_equal": f"must be <= {ctx.get('le')}, got {value!r}",
        "literal_error": f"expected one of {ctx.get('expected')}, got {value!r}",
        "union_tag_invalid": f"unknown {ctx.get('discriminator', '').strip(chr(39))} "
        f"{ctx.get('tag')!r} (known: {ctx.get('expected_tags')})",
        "finite_number": f"expected a finite number, got {value!r}",
    }
    head = kind.split("_")[0]
    what = words.get(kind) or (
        f"expected {expected[head]}, got {value!r}"
        if head in expected and kind.endswith(("_type", "_parsing", "_from_float"))
        else f"expected a mapping, got {value!r}"
        if kind in ("model_type", "dict_type", "model_attributes_type", "dataclass_type")
        else f"{err['msg'].removeprefix('Value error, ')}, got {value!r}"
    )
    if kind == "union_tag_invalid":
        path += "." + ctx.get("discriminator", "").strip("'")
    if kind == "value_error":  # a checking function's message (it names the value)
        what = err["msg"].removeprefix("Value error, ")
    sep = "" if what.startswith("[") else ": "  # "data.bands_nm[1] = 0.6: ..."
    return f"{source}: {path[1:] or 'top level'}{sep}{what}"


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
    try:
        return _adapter(schema).validate_python({} if values is None else values, context=context)
    except ValidationError as exc:
        raise ConfigError(_error_line(exc, values, source)) from None


def load(
    path: str | os.PathLike,
    overrides: Sequence[str] | None,
    parse: Callable[[dict[str, Any], str], T],
) -> T:
    """Read ``path``, apply ``overrides``, and ``parse(values, source)`` into a config.

    Errors are blamed on "<path> + command-line overrides" when the overrides bring them
    in, else on the file (parsed alone once the overridden config has failed).
    """
    values = read_yaml(path)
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
    fields code fills in."""
    if isinstance(config, BaseModel):
        return config.model_dump(mode="json")
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {
            f.name: to_plain(getattr(config, f.name))
            for f in dataclasses.fields(config)
            if f.metadata.get("config_key", True)
        }
    if isinstance(config, dict):
        return {k: to_plain(v) for k, v in config.items()}
    if isinstance(config, list | tuple):
        return [to_plain(v) for v in config]
    return config


def config_yaml(config: Any) -> str:
    """A config (schema, dataclass or plain data) as YAML, keys in schema order;
    :func:`read_yaml` and :func:`build` read it back into the same config."""
    return yaml.safe_dump(to_plain(config), sort_keys=False)
