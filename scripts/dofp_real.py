"""Real polarization-camera raws → s0 / DoLP / AoLP panels, checked against polanalyser.

    python scripts/dofp_real.py ../shared/data/dofp_samples [--out docs/figures/dofp_real.png]

For every ``*_IMX250MZR.png`` in the folder: ``nesp_s2l2.data.dofp.raw_to_stokes`` (camera
Stokes frame), compared with polanalyser's own ``calcStokes(demosaicing(raw))`` (max abs
difference printed), then drawn with ``nesp_s2l2.viz`` (s0 tone-mapped, DoLP in magma, AoLP
as hue with DoLP as brightness; AoLP counter-clockwise from image right). For the fruits
image it also prints how the AoLP turns along the apple's outline (module
``scripts/dofp_test_assets.py`` gives the outline): the concentration of AoLP − φ (the
counter-clockwise reading of the sensor's angles) against AoLP + φ (the clockwise one).
Needs the [dofp] extra (polanalyser, OpenCV).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

# a sibling script: run as ``python scripts/dofp_real.py``, its folder is first on the path
from dofp_test_assets import APPLE

from nesp_s2l2.data.dofp import raw_to_stokes
from nesp_s2l2.io.atomic import save_figure_atomic, write_json_atomic
from nesp_s2l2.io.raw import read_raw
from nesp_s2l2.viz import stokes_panel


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
        small = _block_mean(ours.astype(np.float64), args.reduce)
        stokes = np.concatenate([small, np.zeros(small.shape[:2] + (1,))], axis=-1)[:, :, None]
        ax.imshow(stokes_panel(stokes, ("s0", "dop", "aolp"), gap=8, exposure=None))
        ax.set_title(f"{path.name}: s0 | DoLP (0..1, magma) | AoLP (hue, brightness = DoLP)")
        ax.axis("off")
    fig.suptitle(
        "Real IMX250MZR raws (polanalyser samples, MIT) through nesp_s2l2.data.dofp.raw_to_stokes"
        "\nAoLP in the camera Stokes frame: counter-clockwise from image right"
    )
    fig.tight_layout()
    save_figure_atomic(fig, args.out, dpi=64)
    print(f"wrote {args.out}")
    if "fruits" in numbers:
        print(f"apple outline AoLP turning: {numbers['fruits']['apple_outline']}")
    if args.json:
        write_json_atomic(args.json, numbers)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
