"""Structure from motion with pycolmap (COLMAP's own Python bindings): camera intrinsics and
poses of a folder of ordinary 8-bit images.

:func:`run_sfm` runs COLMAP's standard sparse pipeline as pycolmap's own example does
(colmap/colmap ``python/examples/example.py``): ``extract_features`` (SIFT) →
``match_exhaustive`` → ``incremental_mapping``; of the models it returns the one with the most
registered images is kept and written (COLMAP's binary format) to ``<work>/sparse``, and
returned; :func:`read_sfm` reads such a model back: per registered image its OpenGL camera-to-world
matrix and :class:`~nesp_s2l2.data.types.Intrinsics` (COLMAP's ``OPENCV`` model: ``fx, fy, cx,
cy, k1, k2, p1, p2``, the same radial-tangential formulas and pixel-centre convention as ours),
plus the sparse points.

Poses: COLMAP stores world-to-camera ``cam_from_world`` = [R | t] in OpenCV axes (x right,
y down, z forward); the camera-to-world is [Rᵀ | −Rᵀt], turned into our OpenGL axes by
:func:`nesp_s2l2.data.rays.opencv_to_opengl`.

pycolmap is an optional extra (``pip install 'nesp_s2l2[capture]'``, a 38 MB wheel, 135 MB
installed); :func:`require_pycolmap` says so in one line when it is missing. pycolmap runs in
a child process only (the end of this module says why).
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nesp_s2l2.data.rays import opencv_to_opengl
from nesp_s2l2.data.types import Intrinsics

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

PYCOLMAP_VERSION = "4.2.1"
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


@dataclass
class SfmCamera:
    """One registered image: OpenGL camera-to-world ``(4, 4)`` float64, intrinsics, size."""

    c2w: np.ndarray
    intrinsics: Intrinsics
    width: int
    height: int
    camera_id: int


@dataclass
class SfmResult:
    """A sparse model: ``cameras`` by image name (registered ones only), ``points`` ``(P, 3)``,
    the mean reprojection error in pixels."""

    cameras: dict[str, SfmCamera]
    points: np.ndarray
    reprojection_error_px: float


def require_pycolmap() -> None:
    """ImportError whose one-line message says how to install pycolmap, when it is missing
    (found without importing it: this process never does, see :func:`run_sfm`)."""
    if importlib.util.find_spec("pycolmap") is None:
        raise ImportError(
            "structure from motion needs pycolmap, which is not installed: pip install "
            f"'nesp_s2l2[capture]' (or: pip install pycolmap=={PYCOLMAP_VERSION})"
        )


def c2w_from_cam_from_world(cam_from_world: np.ndarray) -> np.ndarray:
    """COLMAP's world-to-camera ``(3, 4)`` [R | t] (OpenCV axes) → our OpenGL camera-to-world
    ``(4, 4)`` float64."""
    m = np.asarray(cam_from_world, np.float64)
    rot, t = m[:3, :3], m[:3, 3]
    c2w = np.eye(4)
    c2w[:3, :3], c2w[:3, 3] = rot.T, -rot.T @ t
    return opencv_to_opengl(torch.from_numpy(c2w)).numpy()


def cam_from_world_from_c2w(c2w: np.ndarray) -> np.ndarray:
    """Our OpenGL camera-to-world ``(4, 4)`` → COLMAP's world-to-camera ``(3, 4)`` [R | t]
    (the inverse of :func:`c2w_from_cam_from_world`)."""
    c2w_cv = opencv_to_opengl(torch.as_tensor(np.asarray(c2w, np.float64))).numpy()
    rot = c2w_cv[:3, :3].T
    return np.concatenate([rot, (-rot @ c2w_cv[:3, 3])[:, None]], axis=1)


# --------------------------------------------------------------------------- the child process
# pycolmap 4.2.1's extension exports its own zlib and libpng symbols; once it is loaded, Pillow's
# PNG reading and writing in the same process can crash (heap corruption in deflateEnd, seen
# here). So pycolmap runs only in a child Python process (``python -m nesp_s2l2.capture.sfm``),
# which also keeps a COLMAP abort (a glog CHECK failure) from killing the caller. The child
# reports progress and its result as JSON lines on its stdout.


def _quiet_logs(pycolmap: Any, verbose: bool) -> None:
    """COLMAP logs through glog to stderr: keep its warnings and errors unless verbose."""
    pycolmap.logging.minloglevel = 0 if verbose else 2
    pycolmap.logging.logtostderr = True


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


def _model_payload(pycolmap: Any, sparse: Path) -> dict[str, Any]:
    """A sparse model as plain data (picklable, no pycolmap types)."""
    rec = pycolmap.Reconstruction(sparse)
    images = []
    for image in rec.images.values():
        if not image.has_pose:
            continue
        cam = image.camera
        images.append(
            {
                "name": image.name,
                "cam_from_world": np.asarray(image.cam_from_world().matrix()).tolist(),
                "camera_id": int(image.camera_id),
                "model": cam.model_name,
                "params": [float(v) for v in cam.params],
                "width": int(cam.width),
                "height": int(cam.height),
            }
        )
    points = np.array([p.xyz for p in rec.points3D.values()], np.float64).reshape(-1, 3)
    return {
        "images": images,
        "points": points.tolist(),
        "reprojection_error_px": float(rec.compute_mean_reprojection_error()),
    }


def _child_main(argv: list[str]) -> int:
    """``python -m nesp_s2l2.capture.sfm <task json>``: run the task, report as JSON lines on
    stdout (``["stage", name, total]``, ``["update", n]``, ``["done", payload]``,
    ``["error", message]``)."""
    task = json.loads(argv[0])

    def send(*message: Any) -> None:
        print(json.dumps(message, default=lambda a: np.asarray(a).tolist()), flush=True)

    try:
        import pycolmap

        _quiet_logs(pycolmap, task["verbose"])
        if task["task"] == "run":
            settings = SfmSettings(**task["settings"])
            image_dir, work_dir = Path(task["image_dir"]), Path(task["work_dir"])
            sparse = _colmap_pipeline(pycolmap, image_dir, work_dir, settings, send)
            send("done", None if sparse is None else _model_payload(pycolmap, sparse))
        else:
            send("done", _model_payload(pycolmap, Path(task["sparse"])))
    except Exception as exc:  # reported to the parent as one line
        text = str(exc).splitlines()[0] if str(exc) else ""
        send("error", f"{type(exc).__name__}: {text}")
    return 0


def _in_child(
    task: dict[str, Any],
    stage: Callable[[str, int], Callable[[int], None]] | None,
    verbose: bool,
) -> dict[str, Any] | None:
    """Run :func:`_child_main` in a child Python process; its result, or RuntimeError."""
    import subprocess
    import sys

    command = [sys.executable, "-m", "nesp_s2l2.capture.sfm"]
    command.append(json.dumps({**task, "verbose": verbose}))
    report: Callable[[int], None] = lambda n: None  # noqa: E731
    message: list[Any] = []
    with subprocess.Popen(command, stdout=subprocess.PIPE, text=True) as process:
        try:
            for line in process.stdout:
                try:
                    message = json.loads(line)
                except ValueError:
                    continue  # not ours (a library printing to stdout)
                if message[0] == "stage":
                    report = stage(message[1], message[2]) if stage else report
                elif message[0] == "update":
                    report(message[1])
                elif message[0] in ("done", "error"):
                    break
            process.wait(timeout=60)  # it exits after its last message
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    if message and message[0] == "error":
        raise RuntimeError(f"COLMAP failed: {message[1]}")
    if message and message[0] == "done":
        return message[1]
    raise RuntimeError(
        f"COLMAP stopped (exit code {process.returncode}) without a result; run again with "
        "--verbose to see its log"
    )


def _result(payload: dict[str, Any]) -> SfmResult:
    cameras = {}
    for image in payload["images"]:
        if image["model"] != "OPENCV":
            raise ValueError(
                f"SfM image {image['name']}: expected camera model OPENCV, got {image['model']}"
            )
        fx, fy, cx, cy, k1, k2, p1, p2 = image["params"]
        cameras[image["name"]] = SfmCamera(
            c2w=c2w_from_cam_from_world(image["cam_from_world"]),
            intrinsics=Intrinsics(fx, fy, cx, cy, k1=k1, k2=k2, p1=p1, p2=p2),
            width=image["width"],
            height=image["height"],
            camera_id=image["camera_id"],
        )
    points = np.asarray(payload["points"], np.float64).reshape(-1, 3)
    return SfmResult(cameras, points, payload["reprojection_error_px"])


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
    payload = _in_child(task, stage, verbose)
    return None if payload is None else _result(payload)


def read_sfm(sparse_dir: str | os.PathLike) -> SfmResult:
    """Read a model written by :func:`run_sfm` (registered images only; in a child process)."""
    require_pycolmap()
    payload = _in_child({"task": "read", "sparse": str(sparse_dir)}, None, False)
    assert payload is not None
    return _result(payload)


if __name__ == "__main__":
    import sys

    sys.exit(_child_main(sys.argv[1:]))
