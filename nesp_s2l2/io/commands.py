"""The project's console scripts as subprocess commands (``nesp-datagen`` renders datasets in
its own process, so the library itself never imports Mitsuba)."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

__all__ = ["console_script"]


def console_script(name: str) -> list[str]:
    """Command for one of the project's console scripts: next to the Python executable (the
    same environment), else on PATH; ``FileNotFoundError`` when neither has it."""
    exe = Path(sys.executable).with_name(name)
    if exe.is_file():
        return [str(exe)]
    found = shutil.which(name)
    if found:
        return [found]
    raise FileNotFoundError(f"{name} not found next to the Python executable nor on PATH")
