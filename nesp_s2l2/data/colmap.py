"""COLMAP sparse models, read with pycolmap (COLMAP's own Python bindings) in a child process:
per registered image its OpenGL camera-to-world matrix and
:class:`~nesp_s2l2.data.types.Intrinsics`, plus the sparse points.

Poses: COLMAP stores world-to-camera ``cam_from_world`` = [R | t] in OpenCV axes (x right,
y down, z forward); the camera-to-world is [Rᵀ | −Rᵀt], turned into our OpenGL axes by
:func:`nesp_s2l2.data.rays.opencv_to_opengl`. Camera models (COLMAP's ``src/colmap/sensor/
models.h`` parameter orders): ``SIMPLE_PINHOLE`` (f, cx, cy), ``PINHOLE`` (fx, fy, cx, cy),
``SIMPLE_RADIAL`` (f, cx, cy, k), ``RADIAL`` (f, cx, cy, k1, k2) and ``OPENCV`` (fx, fy, cx, cy,
k1, k2, p1, p2): the same radial-tangential formulas and pixel-centre convention as ours
(COLMAP's image coordinates put the top-left corner at (0, 0), pixel centres at +0.5); other
models (fisheye, rational) are refused.

:func:`read_model` reads a model (COLMAP's binary or text format); ``nesp-capture``
(:mod:`nesp_s2l2.capture.sfm`) writes the models it makes with the same child process.
pycolmap is an optional extra (``pip install 'nesp_s2l2[capture]'``, a 38 MB wheel, 135 MB
installed); :func:`require_pycolmap` says so in one line when it is missing. pycolmap runs in a
child process only: pycolmap 4.2.1's extension exports its own zlib and libpng symbols; once it
is loaded, Pillow's PNG reading and writing in the same process can crash (heap corruption in
deflateEnd, seen here). So pycolmap runs only in a child Python process (``python -m <module>``),
which also keeps a COLMAP abort (a glog CHECK failure) from killing the caller. The child
reports progress and its result as JSON lines on its stdout.
"""

from __future__ import annotations

import importlib.util
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nesp_s2l2.data.rays import opencv_to_opengl
from nesp_s2l2.data.types import Intrinsics

__all__ = [
    "PYCOLMAP_VERSION",
    "CAMERA_MODELS",
    "SfmCamera",
    "SfmResult",
    "require_pycolmap",
    "c2w_from_cam_from_world",
    "cam_from_world_from_c2w",
    "quiet_logs",
    "model_payload",
    "result_from_payload",
    "in_child",
    "read_model",
]

PYCOLMAP_VERSION = "4.2.1"
# COLMAP camera model → names of its parameters, in COLMAP's order
CAMERA_MODELS: dict[str, tuple[str, ...]] = {
    "SIMPLE_PINHOLE": ("f", "cx", "cy"),
    "PINHOLE": ("fx", "fy", "cx", "cy"),
    "SIMPLE_RADIAL": ("f", "cx", "cy", "k1"),
    "RADIAL": ("f", "cx", "cy", "k1", "k2"),
    "OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"),
}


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
    (found without importing it: this process never does)."""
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


def quiet_logs(pycolmap: Any, verbose: bool) -> None:
    """COLMAP logs through glog to stderr: keep its warnings and errors unless verbose."""
    pycolmap.logging.minloglevel = 0 if verbose else 2
    pycolmap.logging.logtostderr = True


def model_payload(pycolmap: Any, sparse: Path) -> dict[str, Any]:
    """A sparse model as plain data (picklable, no pycolmap types; in the child process)."""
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


def _intrinsics(model: str, params: list[float], where: str) -> Intrinsics:
    if model not in CAMERA_MODELS:
        raise ValueError(
            f"{where}: COLMAP camera model {model} is not supported (supported: "
            f"{', '.join(CAMERA_MODELS)})"
        )
    names = CAMERA_MODELS[model]
    if len(params) != len(names):
        raise ValueError(f"{where}: {model} takes {len(names)} parameters, got {len(params)}")
    p = dict(zip(names, (float(v) for v in params), strict=True))
    if not all(np.isfinite(v) for v in p.values()):
        raise ValueError(f"{where}: camera parameters are not finite ({params})")
    fx, fy = (p["f"], p["f"]) if "f" in p else (p["fx"], p["fy"])
    lens = {k: p[k] for k in ("k1", "k2", "p1", "p2") if k in p}
    return Intrinsics(fx, fy, p["cx"], p["cy"], **lens)


def result_from_payload(payload: dict[str, Any], source: str = "SfM") -> SfmResult:
    """:class:`SfmResult` of a :func:`model_payload`; one-line errors naming ``source`` and
    the image for an unsupported camera model or a non-finite pose."""
    cameras = {}
    for image in payload["images"]:
        where = f"{source}: image {image['name']}"
        cam_from_world = np.asarray(image["cam_from_world"], np.float64)
        if not np.isfinite(cam_from_world).all():
            raise ValueError(f"{where}: cam_from_world is not finite")
        cameras[image["name"]] = SfmCamera(
            c2w=c2w_from_cam_from_world(cam_from_world),
            intrinsics=_intrinsics(image["model"], image["params"], where),
            width=image["width"],
            height=image["height"],
            camera_id=image["camera_id"],
        )
    points = np.asarray(payload["points"], np.float64).reshape(-1, 3)
    return SfmResult(cameras, points, payload["reprojection_error_px"])


def in_child(
    module: str,
    task: dict[str, Any],
    stage: Callable[[str, int], Callable[[int], None]] | None = None,
    verbose: bool = False,
) -> dict[str, Any] | None:
    """Run ``python -m <module> <task json>`` (a child that reports as JSON lines: ``["stage",
    name, total]``, ``["update", n]``, ``["done", payload]``, ``["error", message]``); its
    payload, or RuntimeError."""
    import subprocess
    import sys

    command = [sys.executable, "-m", module, json.dumps({**task, "verbose": verbose})]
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


def child_main(argv: list[str], run: Callable[[Any, dict[str, Any]], Any] | None = None) -> int:
    """The child's side of :func:`in_child`: task ``"read"`` (a model's payload) or, with
    ``run(pycolmap, task)``, any other task; errors are reported as one line."""
    task = json.loads(argv[0])

    def send(*message: Any) -> None:
        print(json.dumps(message, default=lambda a: np.asarray(a).tolist()), flush=True)

    try:
        import pycolmap

        quiet_logs(pycolmap, task["verbose"])
        if task["task"] == "read":
            send("done", model_payload(pycolmap, Path(task["sparse"])))
        elif run is not None:
            run(pycolmap, {**task, "send": send})
        else:
            raise ValueError(f"unknown task {task['task']!r}")
    except Exception as exc:  # reported to the parent as one line
        text = str(exc).splitlines()[0] if str(exc) else ""
        send("error", f"{type(exc).__name__}: {text}")
    return 0


def read_model(sparse_dir: str | os.PathLike) -> SfmResult:
    """The registered images of the COLMAP model in ``sparse_dir`` (``cameras``, ``images``
    and ``points3D`` as ``.bin`` or ``.txt``; in a child process)."""
    require_pycolmap()
    folder = Path(sparse_dir)
    if not any((folder / f"images{ext}").is_file() for ext in (".bin", ".txt")):
        raise FileNotFoundError(f"{folder}: no COLMAP model (images.bin or images.txt)")
    payload = in_child(__name__, {"task": "read", "sparse": str(folder)})
    assert payload is not None
    return result_from_payload(payload, str(folder))


if __name__ == "__main__":
    import sys

    sys.exit(child_main(sys.argv[1:]))
