#!/usr/bin/env python
"""A real capture's polarizer angle sense (up or down) from the plane-of-incidence tilt of
light reflected by horizontal surfaces, without training
(nesp_s2l2.experiments.angle_sense; its docstring has the physics and the conventions).

Reads the capture with the project's reader (angle_sense "up"), computes per pixel the image
angle psi of the perpendicular to the plane of incidence on a horizontal surface (world up x
ray), and correlates sin 4 phi (measured AoLP) with sin 4 psi within each view over a table
region, DoLP-weighted: positive r means the files' angles count towards image up, negative
towards image down (the other sense is exactly -r). The first row is the primary
configuration; each further row changes one factor of it (region rule, world up, psi's frame,
DoLP threshold). The 95 % intervals are bootstraps over views and over moving blocks of
--block consecutive views; the data decide a sense when both exclude 0 (columns: pixels
counted, psi_sd = within-view spread of psi in degrees, r for both senses, its intervals, the
slope of sin 4 phi on sin 4 psi (1: tilts exactly as psi), r_total pooled without centring per
view, agree = fraction of pixels whose centred tilt signs agree, the per-view median r and how
many views are positive / negative).

python scripts/angle_sense.py /path/to/wwbottle --downscale 2 --out results/angle_sense.json
"""

from __future__ import annotations

import argparse
import sys
import time

from nesp_s2l2.experiments.angle_sense import (
    ALTERNATIVES,
    FRAMES,
    PRIMARY,
    REGIONS,
    UPS,
    capture_angle_sense,
)
from nesp_s2l2.io.atomic import write_json_atomic


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("root", help="capture folder (e.g. an angles folder: I-00/ … masks/)")
    parser.add_argument("--format", default="angles", help="reader format (default: angles)")
    parser.add_argument(
        "--downscale", type=int, default=2, help="box-filter the images d x d (default: 2)"
    )
    parser.add_argument("--response", default="srgb", help="camera response (default: srgb)")
    parser.add_argument(
        "--region",
        choices=REGIONS,
        default=PRIMARY["region"],
        help="primary region rule: below = rows below the object mask's lowest row; "
        "bottom_quarter / bottom_half of the image; outside = all off the object; "
        "top_quarter = a control (default: %(default)s); always off the object mask, rays "
        "pointing down",
    )
    parser.add_argument(
        "--up",
        choices=UPS,
        default=PRIMARY["up"],
        help="primary world up: centres = normal of the plane through the camera centres; "
        "mean = the cameras' mean up vector (default: %(default)s)",
    )
    parser.add_argument(
        "--frame",
        choices=FRAMES,
        default=PRIMARY["frame"],
        help="psi's frame: ray = each pixel's Mitsuba camera frame (the reader's Stokes "
        "frame); image = the camera's x, y (sensor plane) (default: %(default)s)",
    )
    parser.add_argument(
        "--dolp-min",
        type=float,
        default=PRIMARY["dolp_min"],
        help="pixels count where DoLP >= this (default: %(default)s)",
    )
    parser.add_argument(
        "--primary-only", action="store_true", help="only the primary row, no alternatives"
    )
    parser.add_argument(
        "--bootstrap", type=int, default=2000, help="bootstrap resamples (default: 2000)"
    )
    parser.add_argument("--seed", type=int, default=0, help="bootstrap seed (default: 0)")
    parser.add_argument(
        "--block", type=int, default=10, help="views per bootstrap block (default: 10)"
    )
    parser.add_argument("--per-view", action="store_true", help="also print r per view")
    parser.add_argument("--out", help="write the full result as JSON here (atomically)")
    return parser


def _row(result: dict) -> str:
    cfg, pooled = result["config"], result["pooled"]
    name = f"{cfg['region']:<14} {cfg['up']:<7} {cfg['frame']:<5} {cfg['dolp_min']:<5g}"
    if pooled is None:
        return f"{name}  no pixels"
    up, boot, pv = pooled["up"], result["bootstrap"], result["per_view_r"]
    return (
        f"{name} {pooled['pixels']:>9d} {pooled['psi_spread_deg']:>5.2f} "
        f"{up['r']:>+7.3f} [{boot['r_up'][0]:+.3f}, {boot['r_up'][1]:+.3f}] "
        f"[{boot['r_up_blocks'][0]:+.3f}, {boot['r_up_blocks'][1]:+.3f}] "
        f"{-up['r']:>+7.3f} {up['slope']:>+6.2f} {up['r_total']:>+7.3f} "
        f"{up['agree']:>6.3f} {pv['median']:>+7.3f} {pv['positive']:>3d}/{pv['negative']:<3d} "
        f"{result['decision']}"
    )


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    primary = {
        "region": args.region,
        "up": args.up,
        "frame": args.frame,
        "dolp_min": args.dolp_min,
    }
    start = time.perf_counter()
    try:
        out = capture_angle_sense(
            args.root,
            format=args.format,
            downscale=args.downscale,
            response=args.response,
            primary=primary,
            alternatives={} if args.primary_only else ALTERNATIVES,
            bootstrap=args.bootstrap,
            seed=args.seed,
            block=args.block,
        )
    except (FileNotFoundError, ValueError) as exc:
        print(f"angle_sense: {exc}", file=sys.stderr)
        return 2
    out["seconds"] = time.perf_counter() - start
    w, h = out["size"]
    print(f"{out['root']}: {out['views']} views, {w}x{h} pixels (downscale {out['downscale']})")
    for method, vec in out["up"].items():
        print(f"  world up {method}: ({vec[0]:+.4f}, {vec[1]:+.4f}, {vec[2]:+.4f})")
    if out["up_angle_deg"] is not None:
        print(f"  angle between them: {out['up_angle_deg']:.2f} deg")
    print(
        "region         up      frame dolp     pixels psi_sd   r(up) [95%: views]       "
        "[95%: blocks]     r(down)  slope r_total  agree  median  +/-  decision"
    )
    for result in out["results"]:
        print(_row(result))
    if args.per_view:
        first = out["results"][0]
        print("per view (primary): " + " ".join(f"{p['r_up']:+.2f}" for p in first["per_view"]))
    print(f"{out['seconds']:.1f} s")
    if args.out:
        write_json_atomic(args.out, out)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
