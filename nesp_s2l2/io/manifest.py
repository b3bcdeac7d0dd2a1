"""Manifests: "this output was made from these settings", the one way the project records and
checks it.

A manifest is a small JSON file in an output folder naming the program that wrote it and the
fingerprints of the settings the output was made from (:func:`fingerprint`: a hash of their
canonical JSON, so key order, YAML comments and formatting do not count; a changed value
does). :func:`write_manifest` records them; :func:`mismatch` says why a folder was not made
from the expected settings, or None when it was. Used by nesp-datagen (dataset folders,
``.nesp_datagen.json``), the dataset preparation of nesp-train (a stale ``data.root``) and run
folders (``.nesp_run.json``: reuse and resume).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import yaml

from nesp_s2l2.io.atomic import write_json_atomic

__all__ = [
    "DATASET_MANIFEST",
    "fingerprint",
    "source_fingerprint",
    "write_manifest",
    "read_manifest",
    "mismatch",
]

# nesp-datagen's manifest in each dataset folder: fingerprints "settings" (the resolved dataset
# config), "renders" (the same, capture aside) and "source" (:func:`source_fingerprint` of the
# YAML and overrides it was made from)
DATASET_MANIFEST = ".nesp_datagen.json"

_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # the C parser when built


def fingerprint(values: Any) -> str:
    """16 hex digits of the SHA-256 of ``values`` as canonical JSON (sorted keys; tuples as
    lists). Equal settings give equal fingerprints in every process."""
    text = json.dumps(values, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def write_manifest(path: str | os.PathLike, generator: str, **fingerprints: str) -> Path:
    """Write the manifest ``path`` atomically: ``{"generator": ..., "fingerprints": {...}}``."""
    return write_json_atomic(path, {"generator": generator, "fingerprints": dict(fingerprints)})


def read_manifest(path: str | os.PathLike) -> dict[str, str] | None:
    """The fingerprints recorded in the manifest ``path``; None when there is no readable one."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    prints = data.get("fingerprints") if isinstance(data, dict) else None
    return prints if isinstance(prints, dict) else None


def mismatch(path: str | os.PathLike, **expected: str) -> str | None:
    """Why the manifest ``path`` does not record the ``expected`` fingerprints (keyword →
    fingerprint), or None when it records each of them."""
    path = Path(path)
    recorded = read_manifest(path)
    if recorded is None:
        if not path.exists():
            return f"{path.parent} has no manifest {path.name}"
        return f"{path.parent} has a manifest {path.name} of another format or an unreadable one"
    for key, value in expected.items():
        if key not in recorded:
            return f"{path.parent} records no {key} fingerprint (made by another version)"
        if recorded[key] != value:
            return (
                f"{path.parent} was made from other settings (its {key} fingerprint is "
                f"{recorded[key]}, expected {value})"
            )
    return None


def source_fingerprint(config_path: str | os.PathLike, overrides: list[str] | None = None) -> str:
    """The fingerprint of a YAML config as written (its parsed content, so comments and
    formatting do not count) plus the ``key.sub=value`` overrides applied to it. ValueError
    naming the file when it is missing or not YAML."""
    path = Path(config_path)
    try:
        parsed = yaml.load(path.read_text(), Loader=_YAML_LOADER)
    except OSError:
        raise ValueError(f"{path}: no such config file") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    return fingerprint({"config": parsed, "overrides": list(overrides or [])})
