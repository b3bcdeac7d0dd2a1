"""Fig. 11: equirect maps re-projected to perspective views; RMSE per method.

Protocol (paper Fig. 11(a)): the original cubemap → equirect (res × 2res) → back to the
cube's own perspective views (its six faces, same size), both steps with the same method;
RMSE against the original faces. On the Sponza map and on the Mitsuba-rendered cube. For the
Mitsuba scene also an independent check: the equirect → perspective views that look across
cube seams, against Mitsuba renders of exactly those views (the renders have Monte Carlo
noise, a floor under every method's RMSE).

    python scripts/envmap_fig11.py [--res 128]

Writes results/envmap/fig11.{json,md} and docs/figures/envmap_fig11.png.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from envmap_common import (  # noqa: E402
    RESULTS,
    markdown_table,
    rmse,
    save_figure,
    signed_image,
    sponza,
    write_results,
)
from envmap_mitsuba import load_or_render  # noqa: E402

from nesp_s2l2.envmap import resample  # noqa: E402

METHODS = (
    ("frame", {}, "θφ frame"),
    ("s2l2", {}, "S2L2"),
    ("s2l2_renorm", {}, "S2L2 renorm."),
    ("psh", {"order": 24}, "PSH L=24"),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--res", type=int, default=128, help="equirect height")
    args = parser.parse_args(argv)
    res = args.res
    mits, cams, views = load_or_render(RESULTS / "mitsuba", 64, 128)
    payload: dict = {"res": res}
    rows = []
    shown = {}
    for sname, cube in (("Sponza", sponza()), ("Mitsuba", mits)):
        for method, kw, label in METHODS:
            eq = resample(cube, "cubemap", "equirect", res, method, **kw)
            back = np.asarray(resample(eq, "equirect", "cubemap", cube.shape[1], method, **kw))
            err = {
                "s0_rmse": rmse(back[..., 0], cube[..., 0]),
                "s1_rmse": rmse(back[..., 1], cube[..., 1]),
                "s2_rmse": rmse(back[..., 2], cube[..., 2]),
            }
            row = [f"{sname} cube faces", label, err["s0_rmse"], err["s1_rmse"], err["s2_rmse"]]
            if sname == "Mitsuba":
                seam = [
                    np.asarray(resample(eq, "equirect", cam, None, method, **kw)) for cam in cams
                ]
                err["seam_views_s12_rmse"] = rmse(
                    np.stack([v[..., 1:3] for v in seam]), np.stack([v[..., 1:3] for v in views])
                )
                err["per_view_s12_rmse"] = [
                    rmse(a[..., 1:3], b[..., 1:3]) for a, b in zip(seam, views, strict=True)
                ]
                row.append(err["seam_views_s12_rmse"])
                row.append(", ".join(f"{v:.3g}" for v in err["per_view_s12_rmse"]))
                shown[label] = (back, seam)
            else:
                row += ["", ""]
            payload[f"{sname} / {label}"] = err
            rows.append(row)
            print(*row, flush=True)
    table = markdown_table(
        [
            "views",
            "method",
            "s0 RMSE",
            "s1 RMSE",
            "s2 RMSE",
            "Mitsuba views (s1,s2) RMSE vs render",
            "per view: vertical seam, up/side seam, corner, zenith",
        ],
        rows,
    )
    write_results(
        "fig11", payload, f"Cube 64² → equirect {res}x{2 * res} → perspective views:\n\n{table}"
    )

    # Figure: the Mitsuba up face (s1/s0, s2/s0) and one seam view, per method.
    labels = ("θφ frame", "S2L2")
    fig, axes = plt.subplots(2, 6, figsize=(14, 5))
    up = mits[0]
    s0 = np.maximum(up[..., 0].mean(-1), 1e-6)
    signed_image(axes[0, 0], up[..., 1].mean(-1) / s0, 1, "original up face s1/s0")
    signed_image(axes[0, 1], up[..., 2].mean(-1) / s0, 1, "original up face s2/s0")
    v0 = views[3]
    s0v = np.maximum(v0[..., 0].mean(-1), 1e-6)
    signed_image(axes[1, 0], v0[..., 1].mean(-1) / s0v, 1, "Mitsuba zenith view s1/s0")
    signed_image(axes[1, 1], v0[..., 2].mean(-1) / s0v, 1, "Mitsuba zenith view s2/s0")
    for c, label in enumerate(labels):
        back, seam = shown[label]
        for k in (1, 2):
            signed_image(
                axes[0, 2 + 2 * c + k - 1],
                back[0][..., k].mean(-1) / s0,
                1,
                f"{label}: up face s{k}/s0",
            )
            signed_image(
                axes[1, 2 + 2 * c + k - 1],
                seam[1][..., k].mean(-1) / s0v,
                1,
                f"{label}: seam view s{k}/s0",
            )
    fig.tight_layout()
    save_figure(fig, "envmap_fig11")
    return 0


if __name__ == "__main__":
    sys.exit(main())
