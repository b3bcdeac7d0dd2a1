"""Real polarization-camera raws (polanalyser's published IMX250MZR samples, MIT):

- :func:`real_raw_panels`: every ``*_IMX250MZR.png`` of a folder through
  :func:`nesp_s2l2.data.dofp.raw_to_stokes` (camera Stokes frame), compared with polanalyser's
  own ``calcStokes(demosaicing(raw))`` (max abs difference printed), then drawn with
  :mod:`nesp_s2l2.viz` (s0 tone-mapped, DoLP in magma, AoLP as hue with DoLP as brightness;
  AoLP counter-clockwise from image right). For the fruits image it also gives how the AoLP
  turns along the apple's outline (:data:`APPLE`): the concentration of AoLP − φ (the
  counter-clockwise reading of the sensor's angles) against AoLP + φ (the clockwise one).
- :func:`cut_test_assets`: the real-sensor test data of ``tests/assets/dofp_samples/`` cut
  out of those images (all crops at even offsets, so every crop keeps the sensor's 2 x 2
  polarizer phase): ``<name>_crop64_IMX250MZR.png``, a 64 x 64 raw crop of each of the three
  images (fruits: the apple's lower outline; camera: a saturated highlight; polarizer: the
  edge of a sheet); ``polanalyser_reference.npz``, polanalyser's
  ``calcStokes(demosaicing(crop))`` of each crop (float64, (64, 64, 3)), the oracle the tests
  compare ``raw_to_stokes`` with; ``apple_ring_IMX250MZR.png`` + ``apple_ring.json``, eleven
  32 x 32 crops along the lower outline of the apple (polar angle 195°..345°,
  counter-clockwise on screen from image right, at 0.9 of the apple's radius), side by side,
  for the angle-convention test; ``LICENSE`` (MIT, copyright Ryota Maeda) and ``README.md``
  (provenance).

Both need the [dofp] extra (polanalyser, OpenCV); ``scripts/dofp_real.py`` and
``scripts/dofp_test_assets.py`` are their command lines.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from nesp_s2l2.data.dofp import raw_to_stokes
from nesp_s2l2.io.atomic import (
    atomic_path,
    save_figure_atomic,
    write_json_atomic,
    write_text_atomic,
)
from nesp_s2l2.io.raw import read_raw
from nesp_s2l2.viz import stokes_panel

__all__ = ["APPLE", "cut_test_assets", "outline_concentrations", "real_raw_panels"]

CROPS64 = {"fruits": (1024, 440), "camera": (320, 1216), "polarizer": (1056, 1172)}
APPLE = {"centre_row": 634, "centre_col": 734, "radius": 554}  # read off the s0 image, pixels
RING_PHI_DEG = list(range(195, 346, 15))
RING_SIZE = 32

README = """# Real IMX250MZR raw crops (test data)

Cut by `scripts/dofp_test_assets.py` from three raw captures of a Sony IMX250MZR mono
polarization sensor (FLIR BFS-U3-51S5P-C, 8-bit, 2448 x 2048) that were published in the
repository of the polanalyser library (github.com/elerac/polanalyser, folder `images/`,
January 2020) under the MIT licence in `LICENSE` (copyright Ryota Maeda). Crops start at even
rows and columns, so the 2 x 2 polarizer cells keep the sensor's layout [[90, 45], [135, 0]].

- `*_crop64_IMX250MZR.png`: 64 x 64 crops; top-left (row, col): {crops}.
- `polanalyser_reference.npz`: polanalyser {version} `calcStokes(demosaicing(crop,
  COLOR_PolarMono), radians([0, 45, 90, 135]))` of each crop, float64 (64, 64, 3).
- `apple_ring_IMX250MZR.png`: {n} crops of {size} x {size} along the lower outline of the apple
  in `fruits_IMX250MZR.png`, side by side; `apple_ring.json` gives each crop's top-left corner
  and polar angle (counter-clockwise on screen from image right) around the apple's centre.
"""


def cut_test_assets(samples: Path, out: Path) -> None:
    """Write the test data cut out of the raws in ``samples`` (with their ``LICENSE``) into
    ``out`` (module docstring)."""
    import imageio.v3 as iio
    import polanalyser as pa

    angles = np.deg2rad([0.0, 45.0, 90.0, 135.0])
    out.mkdir(parents=True, exist_ok=True)
    reference = {}
    for name, (r0, c0) in CROPS64.items():
        crop = read_raw(samples / f"{name}_IMX250MZR.png")[r0 : r0 + 64, c0 : c0 + 64]
        with atomic_path(out / f"{name}_crop64_IMX250MZR.png") as tmp:
            iio.imwrite(tmp, crop, extension=".png")
        reference[name] = pa.calcStokes(pa.demosaicing(crop, pa.COLOR_PolarMono), angles)
    with atomic_path(out / "polanalyser_reference.npz") as tmp:
        np.savez_compressed(tmp, **reference)

    fruits = read_raw(samples / "fruits_IMX250MZR.png")
    crops, entries = [], []
    for phi_deg in RING_PHI_DEG:
        phi = np.deg2rad(phi_deg)
        row = APPLE["centre_row"] - 0.9 * APPLE["radius"] * np.sin(phi) - RING_SIZE / 2
        col = APPLE["centre_col"] + 0.9 * APPLE["radius"] * np.cos(phi) - RING_SIZE / 2
        r0, c0 = 2 * round(row / 2), 2 * round(col / 2)
        crops.append(fruits[r0 : r0 + RING_SIZE, c0 : c0 + RING_SIZE])
        entries.append({"phi_deg": phi_deg, "row": r0, "col": c0})
    with atomic_path(out / "apple_ring_IMX250MZR.png") as tmp:
        iio.imwrite(tmp, np.concatenate(crops, axis=1), extension=".png")
    ring = {"source": "fruits_IMX250MZR.png", "size": RING_SIZE, **APPLE, "crops": entries}
    write_text_atomic(out / "apple_ring.json", json.dumps(ring, indent=1) + "\n")
    shutil.copyfile(samples / "LICENSE", out / "LICENSE")
    version = getattr(pa, "__version__", None)
    if version is None:
        from importlib.metadata import version as dist_version

        version = dist_version("polanalyser")
    text = README.format(
        crops=", ".join(f"{k} {v}" for k, v in CROPS64.items()),
        version=version,
        n=len(RING_PHI_DEG),
        size=RING_SIZE,
    )
    write_text_atomic(out / "README.md", text)


def _block_mean(stokes: np.ndarray, k: int) -> np.ndarray:
    """Average k × k blocks of an (H, W, 3) Stokes image (linear, so exact for the mean)."""
    h, w = (stokes.shape[0] // k) * k, (stokes.shape[1] // k) * k
    return stokes[:h, :w].reshape(h // k, k, w // k, k, 3).mean((1, 3))


def outline_concentrations(stokes: np.ndarray) -> dict[str, float]:
    """Resultant lengths of exp(2i(AoLP ∓ φ)) over the apple's outline annulus (0.8..0.97 of
    its radius, DoLP > 0.1), φ the counter-clockwise polar angle on screen."""
    rows, cols = np.mgrid[0 : stokes.shape[0], 0 : stokes.shape[1]]
    dr, dc = rows - APPLE["centre_row"], cols - APPLE["centre_col"]
    phi = np.arctan2(-dr, dc)
    radius = np.hypot(dr, dc) / APPLE["radius"]
    c = stokes[..., 1] + 1j * stokes[..., 2]
    sel = (radius > 0.8) & (radius < 0.97) & (np.abs(c) > 0.1 * stokes[..., 0])
    unit = c[sel] / np.abs(c[sel])
    return {
        "counter_clockwise": float(abs((unit * np.exp(-2j * phi[sel])).mean())),
        "clockwise": float(abs((unit * np.exp(2j * phi[sel])).mean())),
        "pixels": int(sel.sum()),
    }


def real_raw_panels(
    files: list[Path], out: Path, reduce: int = 6, json_path: Path | None = None
) -> dict[str, dict]:
    """The s0 / DoLP / AoLP figure of the raw ``files`` at ``out`` (blocks of ``reduce`` ×
    ``reduce`` pixels averaged for display) and the numbers per image (also written to
    ``json_path``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import polanalyser as pa

    numbers: dict[str, dict] = {}
    fig, axes = plt.subplots(len(files), 1, figsize=(12, 3.4 * len(files)), squeeze=False)
    for ax, path in zip(axes[:, 0], files, strict=True):
        raw = read_raw(path)
        ours = raw_to_stokes(raw, "IMX250MZR")
        ref = pa.calcStokes(pa.demosaicing(raw, pa.COLOR_PolarMono), np.deg2rad([0, 45, 90, 135]))
        diff = float(np.abs(ours.astype(np.float64) - ref).max())
        name = path.name.removesuffix("_IMX250MZR.png")
        numbers[name] = {
            "shape": list(raw.shape),
            "dtype": str(raw.dtype),
            "max_abs_diff_vs_polanalyser": diff,
            "max_abs_s0": float(np.abs(ref[..., 0]).max()),
        }
        if name == "fruits":
            numbers[name]["apple_outline"] = outline_concentrations(ours.astype(np.float64))
        print(f"{name}: {raw.shape} {raw.dtype}, max |ours - polanalyser| = {diff:.3g}")
        small = _block_mean(ours.astype(np.float64), reduce)
        stokes = np.concatenate([small, np.zeros(small.shape[:2] + (1,))], axis=-1)[:, :, None]
        ax.imshow(stokes_panel(stokes, ("s0", "dop", "aolp"), gap=8, exposure=None))
        ax.set_title(f"{path.name}: s0 | DoLP (0..1, magma) | AoLP (hue, brightness = DoLP)")
        ax.axis("off")
    fig.suptitle(
        "Real IMX250MZR raws (polanalyser samples, MIT) through nesp_s2l2.data.dofp.raw_to_stokes"
        "\nAoLP in the camera Stokes frame: counter-clockwise from image right"
    )
    fig.tight_layout()
    save_figure_atomic(fig, out, dpi=64)
    print(f"wrote {out}")
    if "fruits" in numbers:
        print(f"apple outline AoLP turning: {numbers['fruits']['apple_outline']}")
    if json_path:
        write_json_atomic(json_path, numbers)
    return numbers
