"""The seam demo's figure: one test view, ground truth and every head, as s0, DoP, AoLP, s1/s0 and
s2/s0 panels and a map of the (s1, s2) error against the ground truth (the seam shows there as
a bright line along the horizon), and the (s1, s2) profile down the image column that crosses
the horizon, where the Duff frame flips (:func:`nesp_s2l2.eval.seam.seam_column`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nesp_s2l2 import viz
from nesp_s2l2.eval.seam import seam_column
from nesp_s2l2.io.atomic import save_figure_atomic

__all__ = ["seam_figure"]


def _polarized_error(stokes: np.ndarray, gt: np.ndarray | None) -> np.ndarray:
    """``(H, W)`` mean over colours of ‖(s1, s2) − (s1, s2)_gt‖ (or ‖(s1, s2)‖ without gt)
    of ``(H, W, C, 4)`` Stokes images."""
    d = stokes[..., 1:3] if gt is None else stokes[..., 1:3] - gt[..., 1:3]
    return np.sqrt((d * d).sum(-1)).mean(-1)


def seam_figure(
    renders: dict[str, dict], gt: np.ndarray, path: str | Path, title: str = ""
) -> None:
    """Figure: rows GT + heads × (s0, DoP, AoLP, s1/s0, s2/s0, |(s1, s2) − GT|), and an (s1, s2)
    profile down the column crossing the horizon. ``renders``: head → :func:`render_view` output."""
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
    rows = np.arange(gt.shape[0])
    seam = np.nonzero(np.diff(np.sign(-dz)) != 0)[0]
    # |(s1, s2) − ground truth| per pixel (mean RGB), one scale for every head (the Duff seam
    # is a bright line along the horizon); the ground-truth row shows |(s1, s2)| itself.
    errors = [_polarized_error(img, None if k == 0 else gt) for k, img in enumerate(images)]
    vmax = float(np.percentile(np.stack(errors[1:]), 99.5)) if len(errors) > 1 else 1.0
    vmax = vmax if vmax > 0 else 1.0
    n = len(names)
    ncols = len(panels) + 1
    fig = plt.figure(figsize=(2.0 * ncols + 4.6, 2.0 * n + 0.4), dpi=80)
    grid = fig.add_gridspec(n, ncols + 2)
    for i, (name, img) in enumerate(zip(names, images, strict=True)):
        for j in range(ncols):
            ax = fig.add_subplot(grid[i, j])
            if j < len(panels):
                ax.imshow(panels[j][1](img), interpolation="nearest")
                label = panels[j][0]
            else:
                top = vmax if i else float(errors[0].max()) or 1.0
                im = ax.imshow(errors[i], cmap="inferno", vmin=0.0, vmax=top)
                label = f"|(s1,s2) − GT| (0–{vmax:.2g}; GT row: |(s1,s2)|)"
                for r in seam:
                    ax.axhline(r + 0.5, color="c", lw=0.5, ls="--", xmin=0.0, xmax=0.04)
                    ax.axhline(r + 0.5, color="c", lw=0.5, ls="--", xmin=0.96, xmax=1.0)
                if i == n - 1:
                    cax = ax.inset_axes([1.03, 0.0, 0.06, 1.0])  # keeps the panel's size
                    fig.colorbar(im, cax=cax).ax.tick_params(labelsize=6)
            ax.axvline(col, color="k", lw=0.4, ls=":")
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(label, fontsize=9 if j < len(panels) else 7)
            if j == 0:
                ax.set_ylabel(name, fontsize=9)
    for k, comp in enumerate((1, 2)):
        ax = fig.add_subplot(grid[:, ncols + k])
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
