"""Fig. 8: a cubemap downsampled ×4 and upsampled back, cubemap-frame vs S2L2 interpolation.

Both steps resample cubemap → cubemap on the sphere (neighbours across face seams). The
conventional method interpolates the Stokes parameters in the cubemap frame field (the
Mitsuba camera frames of the faces, ``method="frame"``: source and destination field are the
same); S2L2 interpolates the frame-free parameters. Errors against the original, over all
pixels and within 2 pixels of a face seam, and crops: perspective views looking across seams
(a vertical seam, an up/side seam, a cube corner), all displayed with the same S2L2
projection so that differences come from the cube → cube resampling only.

    python scripts/envmap_fig8.py

Uses the Sponza cube (64² → 16² → 64²) and the Mitsuba-rendered cube of
scripts/envmap_mitsuba.py (128² → 32² → 128², rendered on first use). Writes
results/envmap/fig8.{json,md} and docs/figures/envmap_fig8.png.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from envmap_common import (  # noqa: E402
    RESULTS,
    cube_seam_mask,
    markdown_table,
    rmse,
    save_figure,
    signed_image,
    sponza,
    write_results,
)
from envmap_mitsuba import load_or_render  # noqa: E402

from nesp_s2l2.envmap import PerspectiveCamera, resample  # noqa: E402

METHODS = (("frame", "cubemap frame"), ("s2l2", "S2L2"), ("s2l2_renorm", "S2L2 renorm."))
CROPS = (
    ("vertical seam", PerspectiveCamera((1.0, 1.0, 0.1), (0, 0, 1), 40.0, 96, 96)),
    ("up/side seam", PerspectiveCamera((0.1, 1.0, 1.0), (0, 0, 1), 40.0, 96, 96)),
    ("cube corner", PerspectiveCamera((1.0, 1.0, 1.0), (0, 0, 1), 40.0, 96, 96)),
)


def down_up(cube: np.ndarray, method: str, factor: int = 4) -> np.ndarray:
    n = cube.shape[1]
    small = resample(cube, "cubemap", "cubemap", n // factor, method)
    return np.asarray(resample(small, "cubemap", "cubemap", n, method))


def main() -> int:
    mits, _, _ = load_or_render(RESULTS / "mitsuba", 128, 64)
    sources = {"Sponza 64²": sponza(), "Mitsuba 128²": mits}
    payload: dict = {}
    rows = []
    crops: dict = {}
    for sname, cube in sources.items():
        seam = cube_seam_mask(cube.shape[1], 2)
        for method, label in METHODS:
            up = down_up(cube, method)
            err = {
                "s0_rmse": rmse(up[..., 0], cube[..., 0]),
                "s12_rmse": rmse(up[..., 1:3], cube[..., 1:3]),
                "s12_rmse_seams": rmse(up[..., 1:3][seam], cube[..., 1:3][seam]),
                "s12_rmse_interior": rmse(up[..., 1:3][~seam], cube[..., 1:3][~seam]),
            }
            payload[f"{sname} / {label}"] = err
            rows.append(
                [
                    sname,
                    label,
                    err["s0_rmse"],
                    err["s12_rmse"],
                    err["s12_rmse_seams"],
                    err["s12_rmse_interior"],
                ]
            )
            if sname.startswith("Mitsuba"):
                crops[label] = up
        if sname.startswith("Mitsuba"):
            crops["original"] = cube
    table = markdown_table(
        ["cube", "method", "s0 RMSE", "(s1,s2) RMSE", "… within 2 px of seams", "… interior"],
        rows,
    )
    write_results(
        "fig8",
        payload,
        "Downsample ×4 then upsample, error vs the original "
        f"(Stokes in the cubemap frames):\n\n{table}",
    )

    labels = ("original", "cubemap frame", "S2L2")
    fig, axes = plt.subplots(len(CROPS), 2 * len(labels), figsize=(13, 6.6))
    for r, (cname, cam) in enumerate(CROPS):
        for c, label in enumerate(labels):
            view = np.asarray(resample(crops[label], "cubemap", cam, None, "s2l2_renorm"))
            s0 = np.maximum(view[..., 0].mean(-1), 1e-6)
            for k in (1, 2):
                signed_image(
                    axes[r, 2 * c + k - 1],
                    view[..., k].mean(-1) / s0,
                    1.0,
                    f"{cname}: {label}, s{k}/s0",
                )
    fig.tight_layout()
    save_figure(fig, "envmap_fig8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
