"""Fig. 12(b): gradient statistics at cubemap face boundaries vs one pixel away.

For every edge pixel of every face, the "gradient" towards its neighbour across the seam
(boundary) and, for comparison, the same difference one pixel inside the face (away); the
Frobenius norm over colour channels and components; the standard deviation of those norms
over all boundary pixels. Quantities: s0; s1:2 in the cubemap frame field (the per-face
Mitsuba camera frames); the S2L2 parameters r1:10; and S2L2 mapped back to s1:2 (both pixels
read in the edge pixel's frame — possible because S2L2 is frame-free). A continuous quantity
has similar statistics at the boundary and one pixel away.

    python scripts/envmap_fig12.py

Writes results/envmap/fig12.{json,md} and docs/figures/envmap_fig12.png.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from envmap_common import RESULTS, markdown_table, save_figure, sponza, write_results  # noqa: E402
from envmap_mitsuba import load_or_render  # noqa: E402

from nesp_s2l2.envmap import sky_map  # noqa: E402
from nesp_s2l2.envmap.analysis import seam_gradient_stats  # noqa: E402

LABELS = {"s0": "s0", "s12": "s1:2 (cube frame)", "r": "S2L2 r1:10", "s12_s2l2": "S2L2 → s1:2"}


def main() -> int:
    mits, _, _ = load_or_render(RESULTS / "mitsuba", 64, 128)
    sources = {"Sponza": sponza(), "Mitsuba": mits, "Rayleigh sky": sky_map("cubemap", 64)}
    payload, rows = {}, []
    for sname, cube in sources.items():
        stats = seam_gradient_stats(cube)
        payload[sname] = stats
        for key, label in LABELS.items():
            at, away = stats[key]
            rows.append([sname, label, at, away, at / away if away else float("nan")])
    table = markdown_table(["map", "quantity", "std at boundary", "std 1 px away", "ratio"], rows)
    write_results("fig12", payload, f"Gradient-norm standard deviations:\n\n{table}")

    fig, axes = plt.subplots(1, len(sources), figsize=(12, 3.4))
    for ax, (sname, stats) in zip(axes, payload.items(), strict=True):
        x = np.arange(len(LABELS))
        at = [stats[k][0] for k in LABELS]
        away = [stats[k][1] for k in LABELS]
        ax.bar(x - 0.2, at, 0.4, label="boundary", color="tab:red")
        ax.bar(x + 0.2, away, 0.4, label="1 px away", color="tab:blue")
        ax.set_xticks(x, list(LABELS.values()), fontsize=7, rotation=15)
        ax.set_title(sname, fontsize=9)
        ax.set_ylabel("std of gradient norm", fontsize=8)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, "envmap_fig12")
    return 0


if __name__ == "__main__":
    sys.exit(main())
