"""Environment maps on disk: the 3×4 cubemap cross, PSH-style files, Stokes EXRs.

Cross layout (docs/conventions.md): a ``(3n, 4n)`` image; row 0 holds the up face in column 1; row 1
left, front, right, back; row 2 the down face in column 1. Faces are stored as they are in the
``(6, n, n, …)`` cubemap (PSH face order up, left, front, right, back, down), row 0 at the top;
the six unused cells are zero.

Files: one EXR with Mitsuba's channel names ``S0.R … S3.B`` (equirect as is, cubemap as the
cross), or PSH-style: one RGB EXR per Stokes component (``load_polarsh``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from nesp_s2l2.io.exr import (
    read_exr_channels,
    read_stokes_exr,
    write_exr_channels,
    write_stokes_exr,
)

__all__ = [
    "CROSS_CELLS",
    "cube_to_cross",
    "cross_to_cube",
    "load_polarsh",
    "save_polarsh",
    "read_envmap",
    "write_envmap",
]

#: (row, column) cell of each face in the 3×4 cross, in PSH face order.
CROSS_CELLS = ((0, 1), (1, 0), (1, 1), (1, 2), (1, 3), (2, 1))


def cube_to_cross(cube: Any) -> np.ndarray:
    """``(6, n, n, …)`` cubemap → ``(3n, 4n, …)`` cross (zeros in the unused cells)."""
    cube = np.asarray(cube)
    if cube.ndim < 3 or cube.shape[0] != 6 or cube.shape[1] != cube.shape[2]:
        raise ValueError(f"cube: expected shape (6, n, n, ...), got {cube.shape}")
    n = cube.shape[1]
    cross = np.zeros((3 * n, 4 * n, *cube.shape[3:]), dtype=cube.dtype)
    for face, (r, c) in enumerate(CROSS_CELLS):
        cross[r * n : (r + 1) * n, c * n : (c + 1) * n] = cube[face]
    return cross


def cross_to_cube(cross: Any) -> np.ndarray:
    """``(3n, 4n, …)`` cross → ``(6, n, n, …)`` cubemap."""
    cross = np.asarray(cross)
    if cross.ndim < 2 or cross.shape[0] % 3 or cross.shape[1] * 3 != cross.shape[0] * 4:
        raise ValueError(f"cross: expected a 3×4 cross of shape (3n, 4n, ...), got {cross.shape}")
    n = cross.shape[0] // 3
    return np.stack([cross[r * n : (r + 1) * n, c * n : (c + 1) * n] for r, c in CROSS_CELLS])


def load_polarsh(pattern: str | os.PathLike) -> np.ndarray:
    """Read a PSH-style polarized cubemap (one 3×4-cross RGB EXR per Stokes component).

    Args:
        pattern: file path containing ``%d``, replaced by 0..3 for s0..s3 (e.g.
            ``".../sponza_64_s%d.exr"``). A missing ``s3`` file means s3 = 0.

    Returns:
        ``(6, n, n, 3, 4)`` float32 cubemap, Stokes parameters in the cube faces' Mitsuba
        camera frames (``nesp_s2l2.envmap.grid("cubemap", n)``), colours R, G, B.
    """
    pattern = str(pattern)
    if "%d" not in pattern:
        raise ValueError(f"pattern: must contain %d (replaced by 0..3), got {pattern!r}")
    components = []
    for k in range(4):
        path = Path(pattern % k)
        if not path.is_file():
            if k == 3 and components:
                components.append(np.zeros_like(components[0]))
                continue
            raise FileNotFoundError(f"PSH cubemap component s{k} not found: {path}")
        channels = read_exr_channels(path)
        missing = [c for c in "RGB" if c not in channels]
        if missing:
            raise ValueError(f"{path}: missing colour channels {missing}; found {sorted(channels)}")
        components.append(np.stack([channels[c] for c in "RGB"], axis=-1))
    shapes = {c.shape for c in components}
    if len(shapes) != 1:
        raise ValueError(f"{pattern}: the four components differ in size: {sorted(shapes)}")
    cross = np.stack(components, axis=-1)  # (3n, 4n, 3, 4)
    return cross_to_cube(cross).astype(np.float32)


def save_polarsh(pattern: str | os.PathLike, cube: Any) -> None:
    """Write a ``(6, n, n, 3, 4)`` cubemap PSH-style: one 3×4-cross RGB EXR per component.

    ``pattern`` contains ``%d`` (0..3 for s0..s3); files are written atomically and read back
    by :func:`load_polarsh` (and by the PSH code).
    """
    pattern = str(pattern)
    if "%d" not in pattern:
        raise ValueError(f"pattern: must contain %d (replaced by 0..3), got {pattern!r}")
    arr = cube.detach().cpu().numpy() if hasattr(cube, "detach") else np.asarray(cube)
    if arr.ndim != 5 or arr.shape[0] != 6 or arr.shape[3:] != (3, 4):
        raise ValueError(f"cube: expected shape (6, n, n, 3, 4), got {arr.shape}")
    cross = cube_to_cross(arr.astype(np.float32))
    for k in range(4):
        write_exr_channels(pattern % k, {c: cross[:, :, i, k] for i, c in enumerate("RGB")})


def read_envmap(path: str | os.PathLike, fmt: str) -> np.ndarray:
    """Read a Stokes EXR (channels ``S0.R … S3.B``) as ``fmt`` ("equirect" or "cubemap").

    A cubemap file holds the 3×4 cross. Returns ``(*grid, C, 4)`` float32.
    """
    stokes = read_stokes_exr(path)
    if fmt == "equirect":
        if stokes.shape[1] != 2 * stokes.shape[0]:
            raise ValueError(f"{path}: an equirect map is (H, 2H), got {stokes.shape[:2]}")
        return stokes
    if fmt == "cubemap":
        return cross_to_cube(stokes)
    raise ValueError(f"fmt: unknown format {fmt!r}; expected 'equirect' or 'cubemap'")


def write_envmap(
    path: str | os.PathLike, image: Any, fmt: str, channels: tuple[str, ...] = ("R", "G", "B")
) -> None:
    """Write a ``(*grid, C, 4)`` map as a Stokes EXR (cubemap as the 3×4 cross), atomically."""
    arr = image.detach().cpu().numpy() if hasattr(image, "detach") else np.asarray(image)
    if fmt == "cubemap":
        arr = cube_to_cross(arr)
    elif fmt != "equirect":
        raise ValueError(f"fmt: unknown format {fmt!r}; expected 'equirect' or 'cubemap'")
    if arr.ndim == 3:
        arr = arr[:, :, None, :]
    if len(channels) != arr.shape[2]:
        raise ValueError(f"channels: {len(channels)} names {channels} for {arr.shape[2]} colours")
    write_stokes_exr(path, arr.astype(np.float32), channels)
