"""Cut the real-sensor test data of tests/assets/dofp_samples/ out of polanalyser's raw images.

    python scripts/dofp_test_assets.py ../shared/data/dofp_samples [--out tests/assets/dofp_samples]

Writes (all crops at even offsets, so every crop keeps the sensor's 2 x 2 polarizer phase):

- ``<name>_crop64_IMX250MZR.png``: a 64 x 64 raw crop of each of the three images (fruits: the
  apple's lower outline; camera: a saturated highlight; polarizer: the edge of a sheet);
- ``polanalyser_reference.npz``: polanalyser's ``calcStokes(demosaicing(crop))`` of each crop
  (float64, (64, 64, 3)), the oracle the tests compare ``raw_to_stokes`` with;
- ``apple_ring_IMX250MZR.png`` + ``apple_ring.json``: eleven 32 x 32 crops along the lower
  outline of the apple (polar angle 195°..345°, counter-clockwise on screen from image right,
  at 0.9 of the apple's radius), side by side, for the angle-convention test;
- ``LICENSE`` (MIT, copyright Ryota Maeda) and ``README.md`` (provenance).

Needs polanalyser and OpenCV (``pip install 'nesp_s2l2[dofp]'``).
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from nesp_s2l2.io.atomic import atomic_path, write_text_atomic
from nesp_s2l2.io.raw import read_raw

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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("samples", type=Path, help="folder with *_IMX250MZR.png and LICENSE")
    parser.add_argument("--out", type=Path, default=Path("tests/assets/dofp_samples"))
    args = parser.parse_args(argv)
    import imageio.v3 as iio
    import polanalyser as pa

    angles = np.deg2rad([0.0, 45.0, 90.0, 135.0])
    args.out.mkdir(parents=True, exist_ok=True)
    reference = {}
    for name, (r0, c0) in CROPS64.items():
        crop = read_raw(args.samples / f"{name}_IMX250MZR.png")[r0 : r0 + 64, c0 : c0 + 64]
        with atomic_path(args.out / f"{name}_crop64_IMX250MZR.png") as tmp:
            iio.imwrite(tmp, crop, extension=".png")
        reference[name] = pa.calcStokes(pa.demosaicing(crop, pa.COLOR_PolarMono), angles)
    with atomic_path(args.out / "polanalyser_reference.npz") as tmp:
        np.savez_compressed(tmp, **reference)

    fruits = read_raw(args.samples / "fruits_IMX250MZR.png")
    crops, entries = [], []
    for phi_deg in RING_PHI_DEG:
        phi = np.deg2rad(phi_deg)
        row = APPLE["centre_row"] - 0.9 * APPLE["radius"] * np.sin(phi) - RING_SIZE / 2
        col = APPLE["centre_col"] + 0.9 * APPLE["radius"] * np.cos(phi) - RING_SIZE / 2
        r0, c0 = 2 * round(row / 2), 2 * round(col / 2)
        crops.append(fruits[r0 : r0 + RING_SIZE, c0 : c0 + RING_SIZE])
        entries.append({"phi_deg": phi_deg, "row": r0, "col": c0})
    with atomic_path(args.out / "apple_ring_IMX250MZR.png") as tmp:
        iio.imwrite(tmp, np.concatenate(crops, axis=1), extension=".png")
    ring = {"source": "fruits_IMX250MZR.png", "size": RING_SIZE, **APPLE, "crops": entries}
    write_text_atomic(args.out / "apple_ring.json", json.dumps(ring, indent=1) + "\n")
    shutil.copyfile(args.samples / "LICENSE", args.out / "LICENSE")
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
    write_text_atomic(args.out / "README.md", text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
