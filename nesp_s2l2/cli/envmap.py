"""``nesp-envmap``: convert polarized environment maps between formats, and view them.

Sub-commands:

- ``convert`` — resample a map into another format with one of the interpolation methods
  (``frame``, ``s2l2``, ``s2l2_renorm``, ``psh``) and write a Stokes EXR;
- ``view`` — write the PNG panels s0 | DoP | AoLP | s1/s0 | s2/s0 of a map;
- ``sky`` — write the analytic Rayleigh sky (an exact test source) in any format.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from nesp_s2l2.cli._args import positive_int
from nesp_s2l2.envmap import (
    FORMATS,
    FRAME_FIELDS,
    METHODS,
    PerspectiveCamera,
    cube_to_cross,
    load_polarsh,
    read_envmap,
    resample,
    sky_map,
    write_envmap,
)

__all__ = ["main", "build_parser"]

EXAMPLES = """examples:
  nesp-envmap convert --in sponza_64_s%d.exr --from cubemap --to equirect --method s2l2 \\
      --res 512 --out sponza_equirect.exr
  nesp-envmap convert --in a.exr --from equirect --to perspective --forward 1,0,0.2 \\
      --fov 70 --res 256 --method s2l2_renorm --out view.exr
  nesp-envmap view --in sponza_equirect.exr --fmt equirect --out sponza.png
  nesp-envmap sky --fmt cubemap --res 64 --out sky_cube.exr
"""


def _vector(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected x,y,z numbers, got {text!r}") from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected three comma-separated numbers, got {text!r}")
    return values  # type: ignore[return-value]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="nesp-envmap",
        description=(
            "Polarized environment maps (Stokes EXRs with channels S0.R ... S3.B; cubemaps as "
            "the 3x4 cross of the PSH code; equirect maps (H, 2H) in the theta-phi frame "
            "field). Resampling is bilinear backward mapping with neighbours looked up on "
            "the sphere."
        ),
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="{convert,view,sky}")

    conv = sub.add_parser(
        "convert",
        help="resample a map into another format",
        description=(
            "Resample a polarized map. Methods: 'frame' interpolates Stokes parameters in one "
            "frame field (--frame-field: the destination's by default; 'src', 'theta_phi', "
            "'duff') and shows the frame-field artifacts; 's2l2' interpolates the frame-free "
            "S2L2 parameters (paper Eq. 24); 's2l2_renorm' also divides the spin-2 part by "
            "the norm of the interpolated direction; 'psh' projects onto polarized spherical "
            "harmonics up to --order and evaluates them (slow, band-limited)."
        ),
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    conv.add_argument(
        "--in",
        dest="input",
        required=True,
        help="input EXR (S0.R ... S3.B), or a PSH-style pattern with %%d for s0..s3",
    )
    conv.add_argument("--from", dest="src_fmt", required=True, choices=FORMATS)
    conv.add_argument("--to", dest="dst_fmt", required=True, choices=(*FORMATS, "perspective"))
    conv.add_argument("--method", default="s2l2", choices=METHODS, help="default: s2l2")
    conv.add_argument(
        "--res",
        type=positive_int,
        required=True,
        help="destination resolution: equirect height (width 2*res), cube face size, or "
        "perspective image width",
    )
    conv.add_argument("--out", required=True, help="output EXR (cubemaps as the 3x4 cross)")
    conv.add_argument(
        "--frame-field",
        default="dst",
        choices=FRAME_FIELDS,
        help="frame field for --method frame (default: dst)",
    )
    conv.add_argument("--order", type=int, default=16, help="PSH order L for --method psh")
    conv.add_argument(
        "--forward",
        type=_vector,
        default=(0.0, 1.0, 0.0),
        help="perspective: viewing direction x,y,z (default 0,1,0)",
    )
    conv.add_argument(
        "--up",
        type=_vector,
        default=(0.0, 0.0, 1.0),
        help="perspective: camera up x,y,z (default 0,0,1)",
    )
    conv.add_argument(
        "--fov",
        type=float,
        default=90.0,
        help="perspective: horizontal field of view in degrees (default 90)",
    )
    conv.add_argument(
        "--height",
        type=positive_int,
        default=None,
        help="perspective: image height (default: --res)",
    )
    conv.add_argument("--overwrite", action="store_true", help="replace an existing --out")

    view = sub.add_parser("view", help="write PNG panels (s0, DoP, AoLP, s1/s0, s2/s0)")
    view.add_argument(
        "--in",
        dest="input",
        required=True,
        help="input EXR, or a PSH-style pattern with %%d (a cubemap)",
    )
    view.add_argument(
        "--fmt",
        required=True,
        choices=(*FORMATS, "perspective"),
        help="format of the input (cubemaps are shown as the 3x4 cross)",
    )
    view.add_argument("--out", required=True, help="output PNG")
    view.add_argument(
        "--panels",
        default="s0,dop,aolp,s1,s2",
        help="comma-separated panels from s0,dop,aolp,s1,s2,s3",
    )
    view.add_argument("--upscale", type=positive_int, default=1, help="pixel magnification")

    sky = sub.add_parser("sky", help="write the analytic Rayleigh sky (exact test source)")
    sky.add_argument("--fmt", required=True, choices=FORMATS)
    sky.add_argument("--res", type=positive_int, required=True)
    sky.add_argument("--sun", type=_vector, default=None, help="direction to the sun x,y,z")
    sky.add_argument("--dop-max", type=float, default=0.8)
    sky.add_argument("--out", required=True)
    sky.add_argument("--overwrite", action="store_true")
    return parser


def _read(path: str, fmt: str) -> np.ndarray:
    if "%d" in path:
        if fmt != "cubemap":
            raise ValueError(f"--in {path!r}: a PSH-style %d pattern is a cubemap, not {fmt}")
        return load_polarsh(path)
    if fmt == "perspective":
        from nesp_s2l2.io.exr import read_stokes_exr

        return read_stokes_exr(path)
    return read_envmap(path, fmt)


def _check_out(path: Path, overwrite: bool) -> None:
    if path.exists() and not overwrite:
        raise ValueError(f"--out {path}: exists (pass --overwrite to replace it)")
    if not path.parent.is_dir():
        raise ValueError(f"--out {path}: folder {path.parent} does not exist")


def _convert(args: argparse.Namespace) -> None:
    out = Path(args.out)
    _check_out(out, args.overwrite)
    image = _read(args.input, args.src_fmt)
    kwargs: dict = {"progress": True}
    if args.method == "frame":
        kwargs["frame_field"] = args.frame_field
    if args.method == "psh":
        kwargs["order"] = args.order
    if args.dst_fmt == "perspective":
        dst = PerspectiveCamera(
            forward=args.forward,
            up=args.up,
            fov_deg=args.fov,
            width=args.res,
            height=args.height or args.res,
        )
    else:
        dst = args.dst_fmt
    start = time.perf_counter()
    result = resample(image, args.src_fmt, dst, args.res, args.method, **kwargs)
    seconds = time.perf_counter() - start
    if args.dst_fmt == "perspective":
        from nesp_s2l2.io.exr import write_stokes_exr

        write_stokes_exr(out, np.asarray(result, dtype=np.float32))
    else:
        write_envmap(out, result, args.dst_fmt)
    print(
        f"{args.input} ({args.src_fmt} {tuple(image.shape[:-2])}) -> {out} ({args.dst_fmt} "
        f"{tuple(result.shape[:-2])}), method {args.method}, {seconds:.2f} s"
    )


def _view(args: argparse.Namespace) -> None:
    from nesp_s2l2.viz import save_stokes_panel

    image = _read(args.input, args.fmt)
    if args.fmt == "cubemap":
        image = cube_to_cross(image)
    panels = [p.strip() for p in args.panels.split(",") if p.strip()]
    out = Path(args.out)
    if not out.parent.is_dir():
        raise ValueError(f"--out {out}: folder {out.parent} does not exist")
    save_stokes_panel(out, image, panels=panels, upscale=args.upscale)
    print(f"wrote {out} ({', '.join(panels)})")


def _sky(args: argparse.Namespace) -> None:
    out = Path(args.out)
    _check_out(out, args.overwrite)
    kwargs = {"dop_max": args.dop_max}
    if args.sun is not None:
        kwargs["sun_dir"] = args.sun
    image = sky_map(args.fmt, args.res, **kwargs)
    write_envmap(out, image.numpy(), args.fmt)
    print(f"wrote {out} (Rayleigh sky, {args.fmt}, res {args.res})")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        {"convert": _convert, "view": _view, "sky": _sky}[args.command](args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"nesp-envmap {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
