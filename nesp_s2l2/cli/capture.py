"""``nesp-capture``: a folder of raw polarization-camera frames → a dataset to train on.

Examples::

    nesp-capture --raw captures/mycam/raw --sensor IMX250MZR --out data/mycam
    nesp-capture --raw captures/mycam/raw --sensor IMX250MZR --out data/mycam --up none
    nesp-train --config configs/experiments/demo.yaml --out runs/mycam \\
        data.root=data/mycam data.generate=null
"""

from __future__ import annotations

import argparse
import sys

from nesp_s2l2.capture.sfm import CAMERA_MODES
from nesp_s2l2.capture.world import UP_CHOICES
from nesp_s2l2.cli._args import positive_int


def _non_negative_int(text: str) -> int:
    return 0 if text.strip() == "0" else positive_int(text)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="nesp-capture",
        description=(
            "Turn raw DoFP frames (8/16-bit grey PNG or TIFF mosaics of one camera, all of "
            "one size) into a dataset of ours: demosaic each frame into camera-frame Stokes "
            "(<out>/images/<name>.exr) with its observed mask (<out>/masks/<name>.npy: s3 "
            "never, saturated pixels not), recover the cameras with COLMAP (pycolmap: SIFT "
            "features, exhaustive matching, incremental mapping; OPENCV intrinsics with "
            "distortion; <out>/sfm/), and write <out>/transforms.json (nerfstudio "
            "intrinsics, OpenGL camera-to-world poses, the scene box from the sparse points, "
            "every N-th frame held out as split 'test'). A finished SfM of the same frames and "
            "settings is reused. Needs the capture extra: pip install 'nesp_s2l2[capture]'."
        ),
        epilog=(
            "Then: nesp-train --config <experiment.yaml> --out <run> data.root=<out> "
            "data.generate=null; nesp-render --run <run> --split test (docs/cameras.md)."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--raw", required=True, help="folder of raw frames (*.png, *.tif)")
    parser.add_argument(
        "--sensor", required=True, help="DoFP sensor: IMX250MZR (mono) or IMX250MYR (colour)"
    )
    parser.add_argument("--out", required=True, help="dataset folder to write")
    parser.add_argument(
        "--white-level",
        type=float,
        default=None,
        help="raw value of a full pixel (default: 255 for 8-bit frames; 65520 for 16-bit "
        "frames whose low 4 bits are 0, i.e. 12-bit frames saved MSB-aligned; else 65535)",
    )
    parser.add_argument(
        "--up",
        default="auto",
        help=f"world up ({'|'.join(UP_CHOICES)}): auto levels the world so that the cameras' "
        "mean up vector is +z; +x … -z name the axis of COLMAP's world that is up; both then "
        "centre the scene box at the origin and scale the cameras' median distance to 4; none "
        "keeps COLMAP's world as it comes",
    )
    parser.add_argument(
        "--holdout-every",
        type=_non_negative_int,
        default=8,
        metavar="N",
        help="hold out frames 0, N, 2N, … (sorted by name) as split 'test' (0: none)",
    )
    parser.add_argument(
        "--holdout",
        default="",
        metavar="NAME,NAME",
        help="hold out these frames (file names or stems) instead of every N-th",
    )
    parser.add_argument(
        "--camera",
        default="single",
        help=f"intrinsics ({'|'.join(CAMERA_MODES)}): one shared camera, or one per frame",
    )
    parser.add_argument(
        "--max-features", type=positive_int, default=8192, help="SIFT features per image"
    )
    parser.add_argument(
        "--init-min-inliers",
        type=positive_int,
        default=100,
        help="matches COLMAP's first image pair needs (lower for small images)",
    )
    parser.add_argument("--seed", type=int, default=0, help="COLMAP's random seed")
    parser.add_argument(
        "--threads", type=int, default=-1, help="CPU threads for COLMAP (-1: all cores)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no tqdm progress bars")
    parser.add_argument("--verbose", action="store_true", help="show COLMAP's own log")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from nesp_s2l2.capture.pipeline import CaptureSettings, dataset_from_raw
    from nesp_s2l2.capture.sfm import SfmSettings

    try:
        settings = CaptureSettings(
            sensor=args.sensor,
            white_level=args.white_level,
            up=args.up,
            holdout_every=args.holdout_every,
            holdout=tuple(n.strip() for n in args.holdout.split(",") if n.strip()),
            sfm=SfmSettings(
                camera_mode=args.camera,
                max_features=args.max_features,
                init_min_inliers=args.init_min_inliers,
                seed=args.seed,
                threads=args.threads,
            ),
        )
        summary = dataset_from_raw(
            args.raw, args.out, settings, progress=not args.no_progress, verbose=args.verbose
        )
    except (ValueError, FileNotFoundError, ImportError) as exc:
        print(f"nesp-capture: error: {exc}", file=sys.stderr)
        return 2
    times = ", ".join(f"{k} {v:.1f} s" for k, v in summary["timings_s"].items())
    print(
        f"[nesp-capture] {summary['out']}: {summary['registered']} of {summary['frames']} "
        f"frames registered ({summary['train']} train, {summary['test']} test), "
        f"{summary['points']} sparse points, reprojection error "
        f"{summary['reprojection_error_px']:.2f} px"
        + (", SfM reused" if summary["sfm_reused"] else "")
        + f"; {times}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
