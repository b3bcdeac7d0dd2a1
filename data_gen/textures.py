"""Texture images of dataset configs (pure numpy): the procedural ``noise`` bitmaps and the
fingerprints of every bitmap a config uses.

:func:`noise_texture` is fractal value noise: per layer k a periodic lattice of
``cells · 2^k`` uniform random values per side, interpolated with the quintic fade
6t⁵ − 15t⁴ + 10t³ (C² smooth), summed with amplitudes ``persistence^k``; a grey field and three
colour fields are each normalized to zero mean and unit standard deviation, mixed by
``saturation`` and mapped to ``mean · (1 + contrast · z)`` clipped to [0.01, 0.99]. Blobs at
every scale and no repeating pattern: distinctive detail for feature matching (a checkerboard's
identical corners are not). Every lattice wraps around, so ``wrap_mode: repeat`` has no seam.

:func:`texture_fingerprints` hashes what each bitmap shows (a file's bytes, a generated
texture's pixels), so the dataset manifest (:mod:`data_gen.manifest`) changes when a texture
file or the generator changes, not only when the config's text does.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from data_gen.config_specs import Bitmap, NoiseSpec

if TYPE_CHECKING:
    from data_gen.config import DatasetConfig

__all__ = ["noise_texture", "texture_fingerprints", "config_bitmaps"]

_CLIP = (0.01, 0.99)


def _value_noise(rng: np.random.Generator, resolution: int, cells: int) -> np.ndarray:
    """``(R, R)`` periodic value noise in [0, 1]: ``cells`` × ``cells`` lattice values,
    quintic-faded bilinear interpolation between them."""
    lattice = rng.random((cells, cells))
    x = np.arange(resolution) * (cells / resolution)
    i0 = np.floor(x).astype(np.int64) % cells
    i1 = (i0 + 1) % cells
    t = x - np.floor(x)
    fade = t * t * t * (t * (6.0 * t - 15.0) + 10.0)
    fy, fx = fade[:, None], fade[None, :]
    top = lattice[np.ix_(i0, i0)] * (1 - fx) + lattice[np.ix_(i0, i1)] * fx
    bottom = lattice[np.ix_(i1, i0)] * (1 - fx) + lattice[np.ix_(i1, i1)] * fx
    return top * (1 - fy) + bottom * fy


def _fractal(rng: np.random.Generator, spec: NoiseSpec) -> np.ndarray:
    """``(R, R)`` sum of the layers, normalized to zero mean and unit standard deviation."""
    total = np.zeros((spec.resolution, spec.resolution))
    for k in range(spec.octaves):
        total += spec.persistence**k * _value_noise(rng, spec.resolution, spec.cells * 2**k)
    return (total - total.mean()) / max(float(total.std()), 1e-12)


@functools.lru_cache(maxsize=16)
def _noise_cached(spec_json: str) -> np.ndarray:
    spec = NoiseSpec.model_validate_json(spec_json)
    rng = np.random.default_rng(spec.seed)
    grey = _fractal(rng, spec)
    colour = np.stack([_fractal(rng, spec) for _ in range(3)], axis=-1)
    z = (1.0 - spec.saturation) * grey[..., None] + spec.saturation * colour
    image = np.clip(spec.mean * (1.0 + spec.contrast * z), *_CLIP).astype(np.float32)
    image.setflags(write=False)
    return image


def noise_texture(spec: NoiseSpec) -> np.ndarray:
    """``(R, R, 3)`` float32 linear reflectance of a ``noise`` spec (read-only; the same
    array for equal specs). Row 0 is the image's top (Mitsuba's v = 0)."""
    return _noise_cached(spec.model_dump_json())


def config_bitmaps(cfg: DatasetConfig) -> dict[str, Bitmap]:
    """Every bitmap texture of the config's materials, by ``<material>.<parameter>``."""
    found = {}
    for name, material in cfg.materials.items():
        for key in type(material).model_fields:
            value = getattr(material, key)
            if isinstance(value, Bitmap):
                found[f"{name}.{key}"] = value
    return found


def _bitmap_fingerprint(bitmap: Bitmap) -> str:
    if bitmap.noise is not None:
        return hashlib.sha256(noise_texture(bitmap.noise).tobytes()).hexdigest()[:16]
    return hashlib.sha256(Path(bitmap.filename).read_bytes()).hexdigest()[:16]


def texture_fingerprints(cfg: DatasetConfig) -> dict[str, str]:
    """``<material>.<parameter>`` → 16 hex digits of the SHA-256 of what the bitmap shows
    (the file's bytes, or the generated pixels); empty without bitmaps."""
    return {key: _bitmap_fingerprint(b) for key, b in config_bitmaps(cfg).items()}
