"""Format-neutral plumbing shared by the readers and writers of :mod:`nesp_s2l2.data.formats`.

Nothing here knows a Stokes scale, a Stokes frame or a peer's camera axes: those stay in each
format's own module. What is here: ``.npz`` keys with one-line errors naming the file and key,
OpenCV's ``K`` ↔ :class:`~nesp_s2l2.data.types.Intrinsics`, IDR's projection-matrix
decomposition (``world_mat_i @ scale_mat_i`` → ``K`` and an OpenCV camera-to-world), view
counts, splits, the PolarDataset assembly, and :class:`Reader`, the base of each format's reader
class with its typed :class:`ReaderOptions`.
"""

from __future__ import annotations

import json
import math
import struct
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict

from nesp_s2l2.data.types import Intrinsics, PolarDataset, View
from nesp_s2l2.io.atomic import atomic_path, write_json_atomic

__all__ = [
    "Reader",
    "ReaderOptions",
    "IdrOptions",
    "LLFF_HOLDOUT",
    "EXPORT_RECORD",
    "load_npz",
    "npz_array",
    "intrinsics_from_K",
    "decompose_projection",
    "idr_projection",
    "box_through",
    "check_view_count",
    "assign_splits",
    "read_export_record",
    "write_export_record",
    "write_png16",
    "write_preview_png",
    "linear_mask",
    "fov_x_of",
    "make_dataset",
    "opencv_view",
    "sphere_normalization",
    "all_views",
]

LLFF_HOLDOUT = 8  # every 8th view is a test view when the folder names no split (LLFF's llffhold)
# What nesp-export adds to a folder it writes (the peers' own code ignores it): the split of each
# view, the radiance that one stored Stokes unit stands for, the scene box in the format's world.
EXPORT_RECORD = "nesp_export.json"


class ReaderOptions(BaseModel):
    """A format's reader options (``load_dataset(root, format, **options)``, the config key
    ``data.format_options``): typed fields with defaults; no other key is accepted."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class IdrOptions(ReaderOptions):
    """The options of the readers of IDR-camera layouts with object masks (PANDORA, NeRSP)."""

    mask_background: bool = False  # pixels outside the object masks unobserved
    normalize: bool = True  # IDR's unit-sphere world (False: the world of world_mat)


class Reader:
    """A dataset layout: ``name`` (``data.format``), typed ``Options``, ``detect(root) -> bool``
    and ``read(root, *, channels, load_images, scene_bbox, dtype, **options) -> PolarDataset``
    (``options``: the fields of ``Options``, validated first by ``formats.load_dataset``)."""

    name: ClassVar[str]
    Options: ClassVar[type[ReaderOptions]] = ReaderOptions


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """All arrays of the ``.npz`` file ``path``; one-line errors naming it."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not found")
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {k: np.asarray(npz[k]) for k in npz.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable .npz file ({exc})") from None


def npz_array(
    arrays: dict[str, np.ndarray], key: str, path: Path, shape: tuple[int, ...] | None = None
) -> np.ndarray:
    """``arrays[key]`` as float64, ``shape`` checked; one-line errors naming ``path`` and key."""
    if key not in arrays:
        known = sorted(arrays)
        listed = ", ".join(known[:6]) + (", ..." if len(known) > 6 else "")
        raise ValueError(f"{path}: missing key {key!r} (it has {listed or 'no arrays'})")
    value = np.asarray(arrays[key], dtype=np.float64)
    if shape is not None and value.shape != shape:
        raise ValueError(f"{path}: key {key!r} has shape {value.shape}, expected {shape}")
    if not np.isfinite(value).all():
        raise ValueError(f"{path}: key {key!r} holds non-finite values")
    return value


def intrinsics_from_K(
    K: np.ndarray, source: str, distortion: Sequence[float] | None = None
) -> Intrinsics:
    """An OpenCV camera matrix ``K`` (3×3 or the top-left of a 4×4) → :class:`Intrinsics`.

    ``K`` must be upper triangular with a positive diagonal (after dividing by ``K[2, 2]``) and
    no skew (our camera model has none): otherwise a one-line ValueError naming ``source``.
    ``cx, cy`` are taken as they are, in our pixel convention (pixel (row, col) centred at
    (col + 0.5, row + 0.5)); a loader that traces pixel col through x = col differs from ours by
    half a pixel (docs/formats.md). ``distortion``: OpenCV's ``(k1, k2, p1, p2[, k3])`` order.
    """
    K = np.asarray(K, dtype=np.float64)[:3, :3]
    if K.shape != (3, 3) or not np.isfinite(K).all():
        raise ValueError(f"{source}: camera matrix must be a finite 3x3, got shape {K.shape}")
    if K[2, 2] == 0:
        raise ValueError(f"{source}: camera matrix has K[2,2] = 0")
    K = K / K[2, 2]
    scale = max(abs(K[0, 0]), abs(K[1, 1]), 1.0)
    if not (K[0, 0] > 0 and K[1, 1] > 0) or np.abs(K[2, :2]).max() > 1e-9 * scale:
        raise ValueError(
            f"{source}: camera matrix is not positive definite upper triangular "
            f"(fx = {K[0, 0]:.6g}, fy = {K[1, 1]:.6g}, last row {K[2].round(6).tolist()})"
        )
    if abs(K[1, 0]) > 1e-9 * scale or abs(K[0, 1]) > 1e-6 * scale:
        raise ValueError(f"{source}: camera matrix has skew {K[0, 1]:.6g} (not supported)")
    coeffs = {"k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "k3": 0.0}
    if distortion is not None:
        d = np.asarray(distortion, dtype=np.float64).ravel()
        if d.size not in (4, 5, 8, 12, 14) or (d.size > 5 and np.any(d[5:] != 0)):
            raise ValueError(
                f"{source}: distortion must be OpenCV's (k1, k2, p1, p2[, k3]), got {d.size} "
                "coefficients (rational and thin-prism terms are not supported)"
            )
        for name, value in zip(("k1", "k2", "p1", "p2", "k3"), d[:5], strict=False):
            coeffs[name] = float(value)
    return Intrinsics(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), **coeffs)


def decompose_projection(P: np.ndarray, source: str) -> tuple[np.ndarray, np.ndarray]:
    """A 3×4 (or 4×4) projection ``P = K [R | t]`` → (``K`` 3×3 with ``K[2, 2] = 1``, the
    OpenCV camera-to-world 4×4: columns x right, y down, z forward, camera centre).

    What IDR's ``load_K_Rt_from_P`` (lioryariv/idr, ``code/utils/rend_util.py``) gets from
    ``cv2.decomposeProjectionMatrix``, by an RQ decomposition in numpy: ``P`` is defined up to
    scale, its sign is chosen so that ``det K R > 0`` (a proper rotation), and ``K`` has a
    positive diagonal. One-line ValueError naming ``source`` for a singular ``P``.
    """
    P = np.asarray(P, dtype=np.float64)[:3, :4]
    if P.shape != (3, 4) or not np.isfinite(P).all():
        raise ValueError(f"{source}: projection must be a finite 3x4 or 4x4, got {P.shape}")
    M = P[:, :3]
    det = float(np.linalg.det(M))
    if not abs(det) > 1e-12 * max(float(np.abs(M).max()), 1e-300) ** 3:
        raise ValueError(f"{source}: projection matrix is singular (det {det:.3g})")
    if det < 0:
        P, M = -P, -M
    # RQ of M through QR of the row-reversed transpose
    flip = np.eye(3)[::-1]
    q, r = np.linalg.qr((flip @ M).T)
    K = flip @ r.T @ flip
    R = flip @ q.T
    signs = np.diag(np.sign(np.diag(K)))
    K, R = K @ signs, signs @ R
    if np.linalg.det(R) < 0:  # cannot happen with det M > 0 and a positive diagonal K
        raise ValueError(f"{source}: projection matrix is not a camera's (improper rotation)")
    centre = -np.linalg.solve(M, P[:, 3])
    c2w = np.eye(4)
    c2w[:3, :3] = R.T
    c2w[:3, 3] = centre
    return K / K[2, 2], c2w


def idr_projection(world_mat: np.ndarray, scale_mat: np.ndarray, normalize: bool) -> np.ndarray:
    """The ``(3, 4)`` projection of an IDR ``cameras.npz`` camera: ``world_mat @ scale_mat``
    (IDR's ``load_K_Rt_from_P`` input: the normalized world, the unit sphere around the object)
    when ``normalize``, else ``world_mat`` alone (the world the file's cameras were given in,
    ``scale_mat`` times larger)."""
    P = np.asarray(world_mat, dtype=np.float64)[:3, :4]
    return P @ np.asarray(scale_mat, dtype=np.float64) if normalize else P


def box_through(box: Any, transform: np.ndarray) -> np.ndarray:
    """``(2, 3)`` axis-aligned box around the 8 corners of ``box`` ``(2, 3)`` mapped by the
    ``(4, 4)`` affine ``transform`` (for IDR's ``scale_mat``, a scale and a shift: exact)."""
    b = np.asarray(box, dtype=np.float64)
    corners = np.array(
        [[b[i, 0], b[j, 1], b[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)]
    )
    mapped = corners @ np.asarray(transform, dtype=np.float64)[:3, :3].T + transform[:3, 3]
    return np.stack((mapped.min(axis=0), mapped.max(axis=0)))


def check_view_count(counts: dict[str, int], root: Path) -> int:
    """The common number of views of ``counts`` (what → how many); a one-line ValueError
    naming every count when they differ."""
    values = set(counts.values())
    if len(values) != 1:
        listed = ", ".join(f"{k}: {v}" for k, v in counts.items())
        raise ValueError(f"{root}: view counts do not match ({listed})")
    n = values.pop()
    if n == 0:
        raise ValueError(f"{root}: no views ({', '.join(counts)})")
    return n


def read_export_record(root: Path, format: str | None = None) -> dict[str, Any] | None:
    """The ``nesp_export.json`` that :func:`write_export_record` left in ``root``, or None;
    with ``format``, a one-line ValueError naming the file when it was written for another."""
    path = root / EXPORT_RECORD
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: malformed JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected a JSON object")
    if format is not None and doc.get("format") != format:
        raise ValueError(f"{path}: key 'format' is {doc.get('format')!r}, expected {format!r}")
    return doc


def write_export_record(
    out: Path,
    dataset: PolarDataset,
    format: str,
    names: list[str],
    *,
    stokes_scale: float = 1.0,
    scene_bbox: Any = None,
    extra: dict[str, Any] | None = None,
) -> None:
    """Write ``out / nesp_export.json`` atomically: each split's views under their exported
    ``names`` (in :func:`all_views` order), ``stokes_scale`` (our radiance per stored unit), the
    scene box in the exported world (default: the dataset's) and the format's own ``extra``
    entries (e.g. NeISF's ``world_scale``, the factor its writer scaled the world by)."""
    doc: dict[str, Any] = {"format": format, "source": str(dataset.root), "splits": {}}
    i = 0
    for split, views in dataset.splits.items():
        doc["splits"][split] = names[i : i + len(views)]
        i += len(views)
    doc["stokes_scale"] = float(stokes_scale)
    box = dataset.scene_bbox if scene_bbox is None else scene_bbox
    doc["scene_bbox"] = np.asarray(box, dtype=np.float64).tolist()
    doc["channels"] = list(dataset.channels)
    doc.update(extra or {})
    write_json_atomic(out / EXPORT_RECORD, doc, indent=1)


def assign_splits(
    names: Sequence[str],
    root: Path,
    *,
    holdout_every: int = LLFF_HOLDOUT,
    holdout: Sequence[str] | None = None,
) -> dict[str, list[int]]:
    """Split name → view indices: the views named in ``holdout`` as ``test`` and the rest as
    ``train`` when it is given (a one-line ValueError for a name that is not a view's); else
    from ``root / nesp_export.json`` when present (it must name each view at most once); else
    every ``holdout_every``-th view (0, 8, 16, … for :data:`LLFF_HOLDOUT`; 0: none) as ``test``
    and the rest as ``train`` (all ``train`` below 2 views)."""
    index = {n: i for i, n in enumerate(names)}
    if holdout is not None:
        unknown = [n for n in holdout if n not in index]
        if unknown:
            listed = ", ".join(list(names)[:6]) + (", ..." if len(names) > 6 else "")
            raise ValueError(
                f"{root}: holdout names views {unknown} that the folder lacks (views: {listed})"
            )
        test = sorted({index[n] for n in holdout})
        out = {"train": [i for i in range(len(names)) if i not in test]}
        return {**out, "test": test} if test else out
    record = read_export_record(root)
    if record is not None and "splits" in record:
        path = root / EXPORT_RECORD
        splits = record["splits"]
        if not isinstance(splits, dict):
            raise ValueError(f"{path}: key 'splits' must map split names to lists of views")
        out: dict[str, list[int]] = {}
        seen: set[str] = set()
        for split, listed in splits.items():
            if split not in ("train", "val", "test") or not isinstance(listed, list):
                raise ValueError(f"{path}: key 'splits.{split}' must be train, val or test")
            for name in listed:
                if name not in index or name in seen:
                    raise ValueError(
                        f"{path}: key 'splits.{split}': view {name!r} unknown or repeated"
                    )
                seen.add(name)
            out[split] = [index[n] for n in listed]
        return out
    if len(names) < 2 or holdout_every == 0:
        return {"train": list(range(len(names)))}
    test = list(range(0, len(names), holdout_every))
    return {"train": [i for i in range(len(names)) if i % holdout_every], "test": test}


def write_png16(path: Path, image: np.ndarray) -> None:
    """Write ``(H, W, 3)`` or ``(H, W, 4)`` uint16 as a 16-bit RGB or RGBA PNG, atomically
    (what ``cv2.imread(path, -1)`` reads back as B, G, R[, A]). Pillow cannot write 16-bit
    colour PNGs, so the few chunks are written here (PNG spec: colour type 2 or 6, bit depth
    16, filter 0 on every row)."""
    image = np.asarray(image)
    if image.dtype != np.uint16 or image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ValueError(
            f"{path}: expected (H, W, 3) or (H, W, 4) uint16, got {image.dtype} {image.shape}"
        )
    height, width, depth = image.shape
    rows = image.astype(">u2").reshape(height, width * depth).view(np.uint8)
    raw = np.concatenate([np.zeros((height, 1), np.uint8), rows], axis=1).tobytes()

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body))
            + kind
            + body
            + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)
        )

    colour_type = 2 if depth == 3 else 6
    ihdr = struct.pack(">IIBBBBB", width, height, 16, colour_type, 0, 0, 0)
    data = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(raw, 6))
        + chunk(b"IEND", b"")
    )
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_preview_png(path: Path, s0: np.ndarray, white: float) -> None:
    """An 8-bit sRGB-ish preview (``(s0 / white) ^ (1 / 2.2)``) of ``s0`` ``(H, W, C)``, grey
    when C is not 3: the "image" the peers' loaders want next to the Stokes files."""
    import imageio.v3 as iio

    s0 = np.asarray(s0, dtype=np.float64)
    if s0.shape[2] != 3:
        s0 = np.repeat(s0.mean(axis=2, keepdims=True), 3, axis=2)
    tone = np.clip(s0 / max(white, 1e-12), 0.0, 1.0) ** (1.0 / 2.2)
    iio.imwrite(path, np.round(tone * 255.0).astype(np.uint8))


def all_views(dataset: PolarDataset) -> list[View]:
    """Every view of ``dataset``, split after split (the order exporters number them in)."""
    return [v for views in dataset.splits.values() for v in views]


def linear_mask(shape: tuple[int, ...], observed: np.ndarray | None = None) -> torch.Tensor:
    """``(H, W, C, 4)`` bool mask of a format without s3: s0..s2 observed (where ``observed``
    ``(H, W)`` is True, default everywhere), s3 never."""
    mask = np.zeros(shape, bool)
    mask[..., :3] = True if observed is None else observed[:, :, None, None]
    return torch.from_numpy(mask)


def fov_x_of(intr: Intrinsics, width: int) -> float:
    """Horizontal field of view of ``intr`` (``View.fov_x``; informational once intrinsics
    are given)."""
    return 2.0 * math.atan(0.5 * width / intr.fl_x)


def make_dataset(
    root: Path,
    views: list[View],
    channels: list[str],
    scene_bbox: Any,
    meta: dict[str, Any],
    wavelengths_nm: list[float] | None = None,
    *,
    holdout_every: int = LLFF_HOLDOUT,
    holdout: Sequence[str] | None = None,
) -> PolarDataset:
    """A :class:`PolarDataset` from ``views`` (in the folder's order), split by
    :func:`assign_splits` (``holdout_every``, ``holdout``: its arguments); ``scene_bbox`` a
    ``(2, 3)`` box (list, array or tensor)."""
    box = torch.as_tensor(np.asarray(scene_bbox, dtype=np.float64))
    if tuple(box.shape) != (2, 3) or not bool((box[1] > box[0]).all()):
        raise ValueError(f"{root}: scene_bbox must be [[xmin, ymin, zmin], [xmax, ymax, zmax]]")
    splits = {
        split: [views[i] for i in idx]
        for split, idx in assign_splits(
            [v.name for v in views], root, holdout_every=holdout_every, holdout=holdout
        ).items()
    }
    return PolarDataset(
        root=str(root),
        channels=channels,
        splits=splits,
        scene_bbox=box,
        meta=meta,
        wavelengths_nm=wavelengths_nm,
    )


def opencv_view(
    name: str,
    c2w_opencv: np.ndarray,
    intr: Intrinsics,
    size: tuple[int, int],
    stokes: torch.Tensor | None,
    mask: torch.Tensor | None,
) -> View:
    """A :class:`View` of an OpenCV camera-to-world ``(4, 4)`` (x right, y down, z forward),
    ``size`` = (width, height)."""
    from nesp_s2l2.data.rays import opencv_to_opengl
    from nesp_s2l2.data.transforms import check_camera_pose

    c2w = torch.from_numpy(np.asarray(c2w_opencv, dtype=np.float64))
    check_camera_pose(c2w, f"view {name!r}")
    return View(
        name=name,
        c2w=opencv_to_opengl(c2w),
        width=size[0],
        height=size[1],
        fov_x=fov_x_of(intr, size[0]),
        stokes=stokes,
        intrinsics=intr,
        mask=mask,
    )


def sphere_normalization(scene_bbox: Any) -> tuple[np.ndarray, np.ndarray]:
    """IDR's ``scale_mat`` for a scene box: the unit sphere → the sphere around the box
    (centre, half diagonal); and the box in the normalized world ``(2, 3)``."""
    box = np.asarray(scene_bbox, dtype=np.float64)
    centre, radius = box.mean(axis=0), 0.5 * float(np.linalg.norm(box[1] - box[0]))
    scale_mat = np.eye(4)
    scale_mat[:3, :3] *= radius
    scale_mat[:3, 3] = centre
    return scale_mat, (box - centre) / radius
