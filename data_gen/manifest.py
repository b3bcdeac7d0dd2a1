"""What a dataset folder was made from, in nesp-datagen's manifest
(:data:`nesp_s2l2.io.manifest.DATASET_MANIFEST`, written and compared with
:mod:`nesp_s2l2.io.manifest`), and the checks built on it:

- ``settings``: the resolved dataset config (any Mitsuba variant renders the same images, so
  ``render.variant`` does not count): ``--resume`` and ``--check``;
- ``renders``: the same without the capture: ``--renders-from`` (only the capture may differ);
- both also hold, when the config has bitmap textures, what each one shows
  (:func:`data_gen.textures.texture_fingerprints`: a changed texture file or noise generator
  renders other images from the same config text);
- ``source``: the YAML and overrides it was made from
  (:func:`nesp_s2l2.io.manifest.source_fingerprint`): nesp-train's check of a stale
  ``data.root`` without importing data_gen.
"""

from __future__ import annotations

from pathlib import Path

from data_gen.config import DatasetConfig
from data_gen.textures import texture_fingerprints
from nesp_s2l2.io.manifest import DATASET_MANIFEST, fingerprint, mismatch, write_manifest

__all__ = [
    "settings_fingerprint",
    "renders_fingerprint",
    "write_dataset_manifest",
    "dataset_mismatch",
    "renders_source_mismatch",
    "resume_mismatch",
]


def _render_settings(cfg: DatasetConfig) -> dict:
    """The resolved config as hashed: ``render.variant`` and the file name aside (any variant
    renders the same images), plus the texture contents when there are bitmaps (configs
    without them keep the fingerprints they always had)."""
    data = cfg.to_dict()
    data.pop("source", None)
    data["render"].pop("variant", None)
    textures = texture_fingerprints(cfg)
    if textures:
        data["textures"] = textures
    return data


def settings_fingerprint(cfg: DatasetConfig) -> str:
    """Fingerprint of the settings that decide a dataset's files (``render.variant`` and
    the config's file name aside)."""
    return fingerprint(_render_settings(cfg))


def renders_fingerprint(cfg: DatasetConfig) -> str:
    """Fingerprint of the settings that decide the clean renders (the capture aside)."""
    data = _render_settings(cfg)
    data.pop("capture", None)
    return fingerprint(data)


def write_dataset_manifest(out: Path, cfg: DatasetConfig, source: str | None) -> None:
    """The manifest of a dataset of ``cfg`` in ``out`` (``source``: the source fingerprint,
    when the config came from a file)."""
    prints = {"settings": settings_fingerprint(cfg), "renders": renders_fingerprint(cfg)}
    if source is not None:
        prints["source"] = source
    write_manifest(out / DATASET_MANIFEST, "nesp-datagen", **prints)


def dataset_mismatch(cfg: DatasetConfig, out: str | Path) -> str | None:
    """Why ``out`` is not a complete nesp-datagen dataset of ``cfg``'s settings, or None when
    it is (its manifest records these settings and ``transforms.json`` exists). Renders
    nothing."""
    out = Path(out)
    reason = mismatch(out / DATASET_MANIFEST, settings=settings_fingerprint(cfg))
    if reason is not None:
        return (
            f"{reason}; {cfg.source} gives other scene, cameras, resolution, spp, seed or capture"
        )
    if not (out / "transforms.json").is_file():
        return f"{out} is incomplete (no transforms.json: views are missing)"
    return None


def renders_source_mismatch(src: Path, out: Path, cfg: DatasetConfig) -> str | None:
    """Why ``src`` cannot lend its renders to a dataset of ``cfg`` in ``out``, or None."""
    if src.resolve() == out.resolve():
        return f"{src} is the output folder itself"
    reason = mismatch(src / DATASET_MANIFEST, renders=renders_fingerprint(cfg))
    if reason is not None:
        return f"{reason}; only the capture may differ (scene, cameras, resolution, spp, seed)"
    return None


def resume_mismatch(out: Path, cfg: DatasetConfig) -> str | None:
    """Why the views in ``out`` cannot be completed with ``cfg``'s settings, or None."""
    reason = mismatch(out / DATASET_MANIFEST, settings=settings_fingerprint(cfg))
    if reason is not None:
        return f"{reason}; use --overwrite to start again"
    return None
