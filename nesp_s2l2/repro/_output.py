"""Atomic file output for the reproductions: write to a temporary name, then ``os.replace``."""

from __future__ import annotations

import os
import uuid
from pathlib import Path
from typing import Any


def _temp_in(path: Path) -> Path:
    """A unique temporary name next to ``path`` (same file system, so ``os.replace`` is
    atomic); created by the writer with the usual permissions (umask), unlike ``mkstemp``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    return path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8); returns the path."""
    path = Path(path)
    tmp = _temp_in(path)
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def save_figure_atomic(fig: Any, path: str | os.PathLike[str], dpi: int = 100) -> Path:
    """Save a matplotlib ``Figure`` as PNG to ``path`` atomically; returns the path."""
    path = Path(path)
    tmp = _temp_in(path)
    try:
        fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
