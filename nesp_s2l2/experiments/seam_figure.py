"""The seam demo's figure: one test view, ground truth and every head, as s0, DoP, AoLP, s1/s0 and
s2/s0 panels, and the (s1, s2) profile down the image column that crosses the horizon, where
the Duff frame flips (:func:`nesp_s2l2.eval.seam.seam_column`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nesp_s2l2 import viz
from nesp_s2l2.eval.seam import seam_column
from nesp_s2l2.io.atomic import save_figure_atomic

__all__ = ["seam_figure"]


def seam_figure(
    renders: dict[str, dict], gt: np.ndarray, path: str | Path, title: str = ""
) -> None:
    """Figure: rows GT + heads × (s0, DoP, AoLP, s1/s0, s2/s0), and an (s1, s2) profile down
    the column crossing the horizon. ``renders``: head → :func:`render_view` output."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ["ground truth", *renders]
    images = [gt] + [r["stokes"].numpy() for r in renders.values()]
    some = next(iter(renders.values()))
    col = seam_column(some["directions"], gt)
    dz = some["directions"][:, col, 2].numpy()
    panels = (
        ("s0", lambda s: viz.s0_image(s)),
        ("DoP", viz.dop_image),
        ("AoLP", viz.aolp_image),
        ("s1/s0", lambda s: viz.component_image(s, 1)),
        ("s2/s0 (±0.1)", lambda s: viz.component_image(s, 2, scale=0.1)),
    )
    n = len(names)
    fig = plt.figure(figsize=(2.0 * len(panels) + 4.2, 2.0 * n + 0.4), dpi=80)
    grid = fig.add_gridspec(n, len(panels) + 2)
    for i, (name, img) in enumerate(zip(names, images, strict=True)):
        for j, (label, make) in enumerate(panels):
            ax = fig.add_subplot(grid[i, j])
            ax.imshow(make(img), interpolation="nearest")
            ax.axvline(col, color="k", lw=0.4, ls=":")
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(label, fontsize=9)
            if j == 0:
                ax.set_ylabel(name, fontsize=9)
    rows = np.arange(gt.shape[0])
    seam = np.nonzero(np.diff(np.sign(-dz)) != 0)[0]
    for k, comp in enumerate((1, 2)):
        ax = fig.add_subplot(grid[:, len(panels) + k])
        for name, img in zip(names, images, strict=True):
            style = dict(color="k", lw=2.0) if name == "ground truth" else dict(lw=1.0)
            ax.plot(img[:, col, :, comp].mean(-1), rows, label=name, **style)
        for s in seam:
            ax.axhline(s + 0.5, color="gray", lw=0.6, ls="--")
        ax.invert_yaxis()
        ax.set_title(f"s{comp} down column {col}", fontsize=9)
        ax.set_xlabel(f"s{comp} (mean RGB)", fontsize=8)
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.set_ylabel("image row (dashed: world z of the ray changes sign)", fontsize=8)
            ax.legend(fontsize=7, loc="lower left")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=80)
    plt.close(fig)
