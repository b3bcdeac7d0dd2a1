"""Cut the real-sensor test data of tests/assets/dofp_samples/ out of polanalyser's raw images
(:func:`nesp_s2l2.experiments.dofp_real.cut_test_assets` lists the files: 64 x 64 crops, the
polanalyser reference, the apple-outline ring, LICENSE and README).

    python scripts/dofp_test_assets.py <polanalyser's images/> [--out tests/assets/dofp_samples]

Needs polanalyser and OpenCV (``pip install 'nesp_s2l2[dofp]'``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from nesp_s2l2.experiments.dofp_real import cut_test_assets


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("samples", type=Path, help="folder with *_IMX250MZR.png and LICENSE")
    parser.add_argument("--out", type=Path, default=Path("tests/assets/dofp_samples"))
    args = parser.parse_args(argv)
    cut_test_assets(args.samples, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
