"""Structure from motion with pycolmap (COLMAP's own Python bindings): camera intrinsics and
poses of a folder of ordinary 8-bit images.

:func:`run_sfm` runs COLMAP's standard sparse pipeline as pycolmap's own example does
(colmap/colmap ``python/examples/example.py``): ``extract_features`` (SIFT) →
``match_exhaustive`` → ``incremental_mapping``; of the models it returns the one with the most
registered images is kept and written (COLMAP's binary format) to ``<work>/sparse``, and
returned (COLMAP's ``OPENCV`` camera model); :func:`read_sfm` reads such a model back
(:func:`nesp_s2l2.data.colmap.read_model`: per registered image its OpenGL camera-to-world
matrix and :class:`~nesp_s2l2.data.types.Intrinsics`, plus the sparse points; the pose
conventions are there).

pycolmap is an optional extra (``pip install 'nesp_s2l2[capture]'``, a 38 MB wheel, 135 MB
installed); :func:`require_pycolmap` says so in one line when it is missing. pycolmap runs in
a child process only (:mod:`nesp_s2l2.data.colmap` says why).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from nesp_s2l2.data.colmap import (
    PYCOLMAP_VERSION,
    SfmCamera,
    SfmResult,
    c2w_from_cam_from_world,
    cam_from_world_from_c2w,
    child_main,
    in_child,
    model_payload,
    read_model,
    require_pycolmap,
    result_from_payload,
)

__all__ = [
    "PYCOLMAP_VERSION",
    "CAMERA_MODES",
    "SfmSettings",
    "SfmCamera",
    "SfmResult",
    "require_pycolmap",
    "c2w_from_cam_from_world",
    "cam_from_world_from_c2w",
    "run_sfm",
    "read_sfm",
]

CAMERA_MODES = ("single", "per-image")


@dataclass(frozen=True)
class SfmSettings:
    """What COLMAP is asked to do (all of it goes into the SfM stage's fingerprint).

    ``camera_mode``: ``single`` (one camera, one set of intrinsics shared by every frame: one
    physical camera with a fixed lens) or ``per-image`` (intrinsics per frame: zoom, several
    cameras). ``max_features``: SIFT features per image. ``min_model_size``: fewest images
    of a model kept. ``init_min_inliers``: matches the first image pair needs (COLMAP's
    default 100; small images have fewer). ``seed``: COLMAP's random seed (RANSAC).
    ``threads``: -1 = all cores.
    """

    camera_mode: str = "single"
    max_features: int = 8192
    min_model_size: int = 3
    init_min_inliers: int = 100
    seed: int = 0
    threads: int = -1
    options: dict[str, Any] = field(default_factory=dict)  # reserved: more mapper options

    def __post_init__(self) -> None:
        if self.camera_mode not in CAMERA_MODES:
            raise ValueError(
                f"--camera: unknown camera mode {self.camera_mode!r} (known: {CAMERA_MODES})"
            )

    def fingerprint_values(self) -> dict[str, Any]:
        return {**asdict(self), "pycolmap": PYCOLMAP_VERSION, "camera_model": "OPENCV"}


def _colmap_pipeline(
    pycolmap: Any, image_dir: Path, work_dir: Path, settings: SfmSettings, send: Callable
) -> Path | None:
    """Features → exhaustive matching → incremental mapping; the largest model written to
    ``work_dir/sparse`` (None when COLMAP made none)."""
    work_dir.mkdir(parents=True, exist_ok=True)
    database = work_dir / "database.db"
    database.unlink(missing_ok=True)
    names = sorted(p.name for p in image_dir.iterdir() if p.is_file())
    pycolmap.set_random_seed(settings.seed)

    send("stage", "features", len(names))
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = "OPENCV"
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = settings.threads
    extraction.sift.max_num_features = settings.max_features
    single = settings.camera_mode == "single"
    pycolmap.extract_features(
        database,
        image_dir,
        image_names=names,
        camera_mode=pycolmap.CameraMode.SINGLE if single else pycolmap.CameraMode.PER_IMAGE,
        reader_options=reader,
        extraction_options=extraction,
        device=pycolmap.Device.cpu,
    )
    send("update", len(names))

    send("stage", "matching", 1)
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = settings.threads
    pycolmap.match_exhaustive(database, matching_options=matching, device=pycolmap.Device.cpu)
    send("update", 1)

    send("stage", "mapping", len(names))
    options = pycolmap.IncrementalPipelineOptions()
    options.num_threads = settings.threads
    options.random_seed = settings.seed
    options.min_model_size = settings.min_model_size
    options.mapper.init_min_num_inliers = settings.init_min_inliers
    for key, value in settings.options.items():
        setattr(options, key, value)
    models_dir = work_dir / "models"
    shutil.rmtree(models_dir, ignore_errors=True)
    models_dir.mkdir()
    models = pycolmap.incremental_mapping(
        database,
        image_dir,
        models_dir,
        options=options,
        initial_image_pair_callback=lambda: send("update", 2),
        next_image_callback=lambda: send("update", 1),
    )
    sparse = work_dir / "sparse"
    shutil.rmtree(sparse, ignore_errors=True)
    best = max(models.values(), key=lambda rec: rec.num_reg_images(), default=None)
    if best is not None:
        sparse.mkdir()
        best.write(sparse)
    shutil.rmtree(models_dir, ignore_errors=True)
    return None if best is None else sparse


def _run_task(pycolmap: Any, task: dict[str, Any]) -> None:
    """The child's ``"run"`` task (:func:`nesp_s2l2.data.colmap.child_main`)."""
    send = task["send"]
    settings = SfmSettings(**task["settings"])
    image_dir, work_dir = Path(task["image_dir"]), Path(task["work_dir"])
    sparse = _colmap_pipeline(pycolmap, image_dir, work_dir, settings, send)
    send("done", None if sparse is None else model_payload(pycolmap, sparse))


def run_sfm(
    image_dir: str | os.PathLike,
    work_dir: str | os.PathLike,
    settings: SfmSettings,
    *,
    stage: Callable[[str, int], Callable[[int], None]] | None = None,
    verbose: bool = False,
) -> SfmResult | None:
    """Features, exhaustive matching and incremental mapping of the images in ``image_dir``
    (in a child process) into ``work_dir`` (``database.db``, and ``sparse/``: the model with
    the most registered images); returns it, or None when COLMAP made no model.

    ``stage(name, total)`` is called as each stage starts (features: per image, matching: one
    step, mapping: per registered image) and returns the function that reports progress.
    RuntimeError when COLMAP fails.
    """
    require_pycolmap()
    task = {
        "task": "run",
        "image_dir": str(image_dir),
        "work_dir": str(work_dir),
        "settings": asdict(settings),
    }
    payload = in_child(__name__, task, stage, verbose)
    return None if payload is None else result_from_payload(payload)


def read_sfm(sparse_dir: str | os.PathLike) -> SfmResult:
    """Read a model written by :func:`run_sfm` (registered images only; in a child process):
    :func:`nesp_s2l2.data.colmap.read_model`."""
    return read_model(sparse_dir)


if __name__ == "__main__":
    import sys

    sys.exit(child_main(sys.argv[1:], _run_task))
