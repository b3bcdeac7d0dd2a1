"""Typed configs: a dataclass schema + a YAML file + ``key.sub=value`` overrides → an instance.

The one config system of the project (experiments, datasets, sweeps), built on OmegaConf
structured configs: OmegaConf reads the YAML (``1e-2`` is the float 0.01, unlike plain
YAML 1.1), parses the dotlist overrides and checks and converts every value against the
dataclass field types; :func:`build` returns a plain dataclass instance
(``OmegaConf.to_object``), so the code that uses a config never sees OmegaConf.

Every error is a :class:`ConfigError` of one line that names the source and the key::

    configs/x.yaml: train.lr: expected float, got 'abc'
    configs/x.yaml: unknown key 'model.widht' (known keys under model: depth, head, ...)
    configs/x.yaml:3: malformed YAML: did not find expected ',' or ']' (while parsing a
        flow sequence from line 2)
    configs/x.yaml + command-line overrides: unknown key 'train.stpes' (known keys ...)

Semantics (those of the hand-written validators this replaces): a YAML section merges into
the schema's defaults; a list or a mapping of entries replaces the default as a whole; a
``null`` section or container means "empty"; fields marked ``metadata=NOT_A_KEY`` are set
by code, never by YAML. Range checks that types cannot express stay in each schema's own
``validate`` method. Values are plain data: a string holding ``${...}`` is an OmegaConf
interpolation.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import os
import re
import types
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue, OmegaConfBaseException

__all__ = [
    "ConfigError",
    "ConfigFileNotFound",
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

# Field metadata of a dataclass field that code fills in (e.g. ``source``): not a YAML key.
NOT_A_KEY = {"config_key": False}

OVERRIDES_SOURCE = "command-line overrides"


class ConfigError(ValueError):
    """A config problem; the one-line message names the file (or command line) and the key."""


class ConfigFileNotFound(ConfigError, FileNotFoundError):
    """The config file does not exist (also a ``FileNotFoundError``)."""


def read_yaml(path: str | os.PathLike) -> dict[str, Any]:
    """A YAML file's top-level mapping as plain data (empty file: ``{}``).

    Raises :class:`ConfigError` naming the file (and the line of a YAML syntax error).
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigFileNotFound(f"{path}: config file not found")
    try:
        loaded = OmegaConf.load(path)
    except yaml.YAMLError as exc:
        mark, context = getattr(exc, "problem_mark", None), getattr(exc, "context", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        what = getattr(exc, "problem", None) or str(exc).replace("\n", " ")
        if context:
            cmark = getattr(exc, "context_mark", None)
            what += f" ({context}" + (f" from line {cmark.line + 1})" if cmark else ")")
        raise ConfigError(f"{where}: malformed YAML: {what}") from None
    except OmegaConfBaseException as exc:
        raise ConfigError(f"{path}: {_first_line(exc)}") from None
    if not isinstance(loaded, DictConfig):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return OmegaConf.to_container(loaded, resolve=False)


def apply_dotlist(
    values: dict[str, Any], overrides: Sequence[str], source: str = "command line"
) -> dict[str, Any]:
    """A copy of the plain mapping ``values`` with ``key.sub=value`` overrides applied.

    Values are YAML (OmegaConf's rules: ``1e-2`` is a float, ``null`` is None, ``[1, 2]`` a
    list); a mapping value merges into the section, anything else replaces. Keys may index
    lists (``cameras.groups[0].count=3``). Unknown keys are caught by :func:`build`.
    """
    node = OmegaConf.create(values)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"{source}: override {item!r} is not of the form key.sub=value")
        key = item.split("=", 1)[0].strip()
        if not key or not all(key.split(".")):
            raise ConfigError(f"{source}: override {item!r}: empty key component")
        try:
            node.merge_with_dotlist([item])
        except (OmegaConfBaseException, yaml.YAMLError) as exc:
            raise ConfigError(f"{source}: override {item!r}: {_first_line(exc)}") from None
    return OmegaConf.to_container(node, resolve=False)


def build(schema: type[T], values: Any, source: str) -> T:
    """Check ``values`` (plain data, as read from YAML) against the dataclass ``schema``
    and return the typed instance; :class:`ConfigError` names ``source`` and the key."""
    node = _structured(schema)
    _merge(node, schema, values, "", source)
    try:
        return OmegaConf.to_object(node)
    except MissingMandatoryValue as exc:
        raise ConfigError(f"{source}: {exc.full_key}: missing (required)") from None
    except OmegaConfBaseException as exc:
        raise ConfigError(f"{source}: {exc.full_key}: {_first_line(exc)}") from None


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
    """A config dataclass as plain data (dicts, lists, scalars), without ``NOT_A_KEY`` fields."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {
            f.name: to_plain(getattr(config, f.name))
            for f in dataclasses.fields(config)
            if f.metadata.get("config_key", True)
        }
    if isinstance(config, dict):
        return {k: to_plain(v) for k, v in config.items()}
    if isinstance(config, (list, tuple)):
        return [to_plain(v) for v in config]
    return config


def config_yaml(config: Any) -> str:
    """A config (dataclass or plain data) as YAML, keys in schema order; :func:`read_yaml`
    and :func:`build` read it back into the same config."""
    return yaml.safe_dump(to_plain(config), sort_keys=False)


# ------------------------------------------------------------------ schema walk
def _first_line(exc: BaseException) -> str:
    text = str(getattr(exc, "msg", None) or exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _optional(tp: Any) -> tuple[bool, Any]:
    """(whether None is allowed, the annotation without None)."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) < len(typing.get_args(tp)) and len(args) == 1:
            return True, args[0]
    return tp is Any, tp


def _describe(tp: Any) -> str:
    """A field type in words: ``int``, ``a list of float``, ``float or null``."""
    optional, inner = _optional(tp)
    if optional and inner is not Any:
        return f"{_describe(inner)} or null"
    origin, args = typing.get_origin(inner), typing.get_args(inner)
    if origin is list:
        return f"a list of {_describe(args[0]) if args else 'values'}"
    if origin is dict or dataclasses.is_dataclass(inner):
        return "a mapping"
    return "anything" if inner is Any else getattr(inner, "__name__", str(inner))


def _is_section(tp: Any) -> bool:
    return dataclasses.is_dataclass(tp) and isinstance(tp, type)


@functools.cache
def _schema_node(cls: type) -> DictConfig:
    return OmegaConf.structured(cls)


def _structured(cls: type) -> DictConfig:
    """A fresh structured node of ``cls`` holding its defaults (a copy: building one from
    the dataclass takes OmegaConf several times longer)."""
    return copy.deepcopy(_schema_node(cls))


def _section(cls: type, values: Any, where: str, source: str) -> DictConfig:
    node = _structured(cls)
    _merge(node, cls, values, where, source)
    return node


def _merge(node: DictConfig, cls: type, values: Any, where: str, source: str) -> None:
    """Merge plain ``values`` into the structured ``node`` of dataclass ``cls``, key by key,
    so that every error names its full key (OmegaConf's own merge loses the path inside
    lists of sections) and lists/mappings of entries replace their defaults."""
    if values is None:
        return
    if not isinstance(values, dict):
        raise ConfigError(f"{source}: {where or 'top level'}: expected a mapping, got {values!r}")
    hints = typing.get_type_hints(cls)
    known = [f.name for f in dataclasses.fields(cls) if f.metadata.get("config_key", True)]
    leaves: dict[str, Any] = {}  # plain values, merged at once (one OmegaConf call is slow)
    for key, value in values.items():
        full = f"{where}.{key}" if where else str(key)
        if key not in known:
            raise ConfigError(
                f"{source}: unknown key {full!r} (known keys under "
                f"{where or 'the top level'}: {', '.join(sorted(known))})"
            )
        optional, tp = _optional(hints[key])
        origin, args = typing.get_origin(tp), typing.get_args(tp)
        if value is None and not optional:
            value = {} if origin is dict or _is_section(tp) else [] if origin is list else None
        if value is None:
            _assign(node, key, None, hints[key], full, source)
        elif _is_section(tp):
            if node[key] is None:
                node[key] = _structured(tp)
            _merge(node[key], tp, value, full, source)
        elif origin is list and args and _is_section(args[0]):
            if not isinstance(value, list):
                raise ConfigError(f"{source}: {full}: expected {_describe(tp)}, got {value!r}")
            node[key] = [_section(args[0], v, f"{full}[{i}]", source) for i, v in enumerate(value)]
        elif origin is dict and args:
            if not isinstance(value, dict):
                raise ConfigError(f"{source}: {full}: expected {_describe(tp)}, got {value!r}")
            node[key] = {}
            for name, v in value.items():
                if _is_section(args[1]):
                    node[key][name] = _section(args[1], v, f"{full}.{name}", source)
                else:
                    _assign(node[key], name, v, args[1], f"{full}.{name}", source)
        else:
            leaves[key] = value
    if leaves:
        try:
            node.merge_with(leaves)
        except OmegaConfBaseException as exc:
            for key, value in leaves.items():  # which one: merge them one by one
                _assign(node, key, value, hints[key], f"{where}.{key}" if where else key, source)
            raise ConfigError(f"{source}: {where or 'top level'}: {_first_line(exc)}") from None


def _assign(node: DictConfig, key: Any, value: Any, tp: Any, full: str, source: str) -> None:
    """``node[key] = value``, OmegaConf checking and converting it against ``tp`` (a merge:
    OmegaConf's own conversion path; ``value`` is never a mapping merged into a default)."""
    try:
        node.merge_with({key: value})
    except OmegaConfBaseException as exc:
        # A bad list item: OmegaConf's key ends with its index ([1] or [1][0]).
        index = re.search(r"((?:\[\d+\])+)$", str(exc.full_key or ""))
        bad, bad_tp = value, tp
        for i in re.findall(r"\[(\d+)\]", index.group(1) if index else ""):
            bad_tp = (typing.get_args(_optional(bad_tp)[1]) or (Any,))[0]
            bad = bad[int(i)] if isinstance(bad, list) and int(i) < len(bad) else bad
        where = full + (index.group(1) if index else "")
        raise ConfigError(f"{source}: {where}: expected {_describe(bad_tp)}, got {bad!r}") from None
