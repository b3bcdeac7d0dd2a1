#!/usr/bin/env python
"""Held-out quality of runs on a real capture against training time: the PSNR-against-time
chart and the table of docs/real_capture.md.

python scripts/real_capture.py --run s2l2=runs/wwbottle_s2l2 --run duff=runs/wwbottle_duff \\
    --curve-views 000 016 032 048 --out docs/figures/real_capture_psnr.png \\
    --json results/real_capture.json

Each run is a nesp-train folder trained with train.snapshot_seconds (wwbottle.yaml has them);
its snapshots are rendered at the views' full resolution with a progress bar and cached in
<run>/snapshots/: a second call renders nothing again (it reads the capture once more
and redraws).
"""

from __future__ import annotations

import argparse
import sys

from nesp_s2l2.experiments.real_capture import capture_chart, capture_curves, capture_table
from nesp_s2l2.io.atomic import write_json_atomic


def _run(text: str) -> tuple[str, str]:
    label, sep, path = text.partition("=")
    if not sep or not label or not path:
        raise argparse.ArgumentTypeError(f"--run {text!r}: expected LABEL=RUN_FOLDER")
    return label, path


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument(
        "--run",
        type=_run,
        action="append",
        required=True,
        help="LABEL=RUN_FOLDER (labels s2l2 and duff get the heads' colours); repeat",
    )
    parser.add_argument(
        "--curve-views",
        nargs="+",
        default=None,
        help="held-out views the curve is scored on (default: all of them)",
    )
    parser.add_argument(
        "--table-seconds",
        nargs="+",
        type=float,
        default=[900.0, 3600.0],
        help="snapshot times scored on every held-out view, for the table",
    )
    parser.add_argument(
        "--ceiling",
        type=float,
        default=None,
        help="the data's noise ceiling in dB, drawn as a line (scripts/real_capture_noise.py)",
    )
    parser.add_argument("--out", required=True, help="chart PNG to write")
    parser.add_argument("--json", default=None, help="also write the scores as JSON here")
    parser.add_argument("--device", default="cpu", help="cpu, cuda or auto")
    args = parser.parse_args()
    runs = dict(args.run)
    try:
        scored = capture_curves(runs, args.curve_views, args.table_seconds, args.device)
    except (FileNotFoundError, ValueError) as exc:
        print(f"real_capture: {exc}", file=sys.stderr)
        return 2
    n = None if args.curve_views is None else len(args.curve_views)
    capture_chart(scored, args.out, curve_views=n, ceiling=args.ceiling)
    if args.json:
        write_json_atomic(args.json, scored)
    print(capture_table(scored), end="")
    print(f"[real_capture] chart: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
