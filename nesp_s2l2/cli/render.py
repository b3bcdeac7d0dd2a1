"""``nesp-render``: render a trained run — held-out views with metrics, or an orbit GIF.

Examples::

    nesp-render --run runs/demo_s2l2 --split test --out runs/demo_s2l2/render_test
    nesp-render --run runs/demo_s2l2 --orbit 36 --out runs/demo_s2l2/orbit
    nesp-render --run runs/spectral --split test --wavelengths 505,555.5   # spectral runs
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="nesp-render",
        description=(
            "Render a run written by nesp-train. For --split: per view <name>.exr (camera-"
            "frame Stokes, channels S0.R … S3.B; --s2l2-channels adds S2L2_00.R … S2L2_11.B), "
            "PNGs (<name>_s0/_dop/_aolp/_s1/_s2.png, <name>_panel.png = prediction over "
            "ground truth) and metrics.json. For --orbit N: N views on a circle around the "
            "scene, their EXR/PNGs and orbit.gif."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--run", required=True, help="run folder (config.yaml + checkpoints/)")
    parser.add_argument(
        "--out", help="output folder (default: <run>/render_<split> or <run>/orbit)"
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--split", default=None, help="dataset split to render (default: test)")
    group.add_argument("--orbit", type=int, metavar="N", help="render an N-view orbit + GIF")
    parser.add_argument(
        "--s2l2-channels", action="store_true", help="also store the 12×C S2L2 values in each EXR"
    )
    parser.add_argument(
        "--wavelengths",
        metavar="NM,NM,...",
        help="spectral runs (model.spectral): render at these wavelengths in nm, any in the "
        "trained range (default: eval.bands_nm, else the training bands); metrics when the "
        "dataset has a band at each",
    )
    parser.add_argument(
        "--extrapolate",
        action="store_true",
        help="allow --wavelengths outside the trained range (default: an error)",
    )
    parser.add_argument("--device", default=None, help="override train.device (cpu, cuda, auto)")
    parser.add_argument("--chunk", type=int, default=16384, help="rays rendered at once")
    return parser


def _wavelengths(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(
            f"--wavelengths: expected numbers in nm (e.g. 505,555.5), got {text!r}"
        ) from None


def _number(value: float | None) -> str:
    """A metric for the summary line (None: not measurable, e.g. no rays near the Duff plane)."""
    return "n/a" if value is None else f"{value:.3f}"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from nesp_s2l2.eval.export import render_orbit, render_split
    from nesp_s2l2.train.runs import load_run

    try:
        wavelengths = _wavelengths(args.wavelengths)
        config, model, dataset = load_run(args.run, args.device)
        device = next(model.parameters()).device
        if wavelengths is None and model.spectral:
            wavelengths = config.eval.bands_nm
        extrapolate = args.extrapolate or config.eval.extrapolate
        if args.orbit is not None:
            out = Path(args.out or Path(args.run) / "orbit")
            gif = render_orbit(
                model,
                dataset,
                args.orbit,
                out,
                args.chunk,
                device,
                wavelengths_nm=wavelengths,
                extrapolate=extrapolate,
            )
            print(f"[nesp-render] {args.orbit} orbit views and {gif}")
            return 0
        split = args.split or config.data.eval_split
        out = Path(args.out or Path(args.run) / f"render_{split}")
        metrics = render_split(
            model,
            dataset,
            split,
            out,
            args.chunk,
            config.eval.band_degrees,
            args.s2l2_channels,
            device,
            wavelengths_nm=wavelengths,
            extrapolate=extrapolate,
        )
    except (ValueError, FileNotFoundError) as exc:
        print(f"nesp-render: error: {exc}", file=sys.stderr)
        return 2
    if metrics:
        print(
            f"[nesp-render] {out}: s0 PSNR {metrics['s0_psnr']:.2f} dB, Stokes PSNR "
            f"{metrics['stokes_psnr']:.2f} dB, J = {_number(metrics['jump_score'])}, "
            f"Jex = {_number(metrics['jump_excess'])}"
        )
    else:
        print(f"[nesp-render] wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
