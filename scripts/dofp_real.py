"""Real polarization-camera raws → s0 / DoLP / AoLP panels, checked against polanalyser
(:func:`nesp_s2l2.experiments.dofp_real.real_raw_panels`; for the fruits image, how the AoLP
turns along the apple's outline). Needs the [dofp] extra (polanalyser, OpenCV).

    python scripts/dofp_real.py tests/assets/dofp_samples --out results/dofp_real_crops.png
    python scripts/dofp_real.py <polanalyser's images/> [--out docs/figures/dofp_real.png]

The first runs on the crops the repository ships; the second, on the full-size raws of
github.com/elerac/polanalyser (MIT), also measures the apple's outline (docs/cameras.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from nesp_s2l2.experiments.dofp_real import real_raw_panels


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path, help="folder with *_IMX250MZR.png raw captures")
    parser.add_argument("--out", type=Path, default=Path("docs/figures/dofp_real.png"))
    parser.add_argument("--reduce", type=int, default=6, help="block-average factor for display")
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = parser.parse_args(argv)
    files = sorted(args.folder.glob("*_IMX250MZR.png"))
    if not files:
        parser.error(f"no *_IMX250MZR.png in {args.folder}")
    real_raw_panels(files, args.out, args.reduce, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
