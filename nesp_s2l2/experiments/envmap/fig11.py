"""Paper Fig. 11: equirect maps re-projected to perspective views; RMSE per method.

Protocol (paper Fig. 11(a)): the original cubemap → equirect (res × 2res) → back to the
cube's own perspective views (its six faces, same size), both steps with the same method;
RMSE against the original faces. On the Sponza map and on a Mitsuba-rendered cube. For the
rendered scene also an independent check: the equirect → perspective views that look across
cube seams, against renders of exactly those views (the renders have Monte Carlo noise, a
floor under every method's RMSE).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from tqdm.auto import tqdm

from nesp_s2l2.envmap import PerspectiveCamera, resample
from nesp_s2l2.experiments.envmap.common import (
    EnvmapFigure,
    markdown_table,
    rmse,
    signed_image,
    stokes_ratio_image,
)

__all__ = ["METHODS", "run_fig11", "plot_fig11"]

#: (method, resample keywords, label) compared.
METHODS = (
    ("frame", {}, "θφ frame"),
    ("s2l2", {}, "S2L2"),
    ("s2l2_renorm", {}, "S2L2 renorm."),
    ("psh", {"order": 24}, "PSH L=24"),
)
_SHOWN = ("θφ frame", "S2L2")
_HEADER = [
    "views",
    "method",
    "s0 RMSE",
    "s1 RMSE",
    "s2 RMSE",
    "Mitsuba views (s1,s2) RMSE vs render",
    "per view: vertical seam, up/side seam, corner, zenith",
]


def run_fig11(
    sponza: np.ndarray,
    rendered: np.ndarray,
    cameras: Sequence[PerspectiveCamera],
    renders: Sequence[np.ndarray],
    res: int,
    progress: bool = True,
) -> EnvmapFigure:
    """Round-trip errors on ``sponza`` and on the ``rendered`` cube ``(6, n, n, 3, 4)``, and the
    rendered scene's ``cameras`` against their ``renders`` ``(H, W, 3, 4)``.

    ``arrays``: ``"rendered"`` (the cube), ``"renders"``, and ``"shown"``: label →
    (round-trip cube, list of seam views) on the rendered scene, for :func:`plot_fig11`.
    """
    if len(cameras) != len(renders):
        raise ValueError(f"cameras: {len(cameras)} cameras but {len(renders)} renders")
    payload: dict = {"res": res}
    rows = []
    shown = {}
    sources = (("Sponza", sponza), ("Mitsuba", rendered))
    bar = tqdm(total=len(sources) * len(METHODS), desc="fig11", disable=not progress)
    for sname, cube in sources:
        for method, kw, label in METHODS:
            bar.set_postfix_str(f"{sname}: {label}")
            eq = resample(cube, "cubemap", "equirect", res, method, **kw)
            back = np.asarray(resample(eq, "equirect", "cubemap", cube.shape[1], method, **kw))
            err = {f"s{k}_rmse": rmse(back[..., k], cube[..., k]) for k in range(3)}
            row = [f"{sname} cube faces", label, *err.values()]
            if cube is rendered:
                seam = [
                    np.asarray(resample(eq, "equirect", cam, None, method, **kw)) for cam in cameras
                ]
                err["seam_views_s12_rmse"] = rmse(
                    np.stack([v[..., 1:3] for v in seam]), np.stack([v[..., 1:3] for v in renders])
                )
                err["per_view_s12_rmse"] = [
                    rmse(a[..., 1:3], b[..., 1:3]) for a, b in zip(seam, renders, strict=True)
                ]
                row.append(err["seam_views_s12_rmse"])
                row.append(", ".join(f"{v:.3g}" for v in err["per_view_s12_rmse"]))
                shown[label] = (back, seam)
            else:
                row += ["", ""]
            payload[f"{sname} / {label}"] = err
            rows.append(row)
            bar.update()
    bar.close()
    text = (
        f"Cube 64² → equirect {res}x{2 * res} → perspective views:\n\n"
        f"{markdown_table(_HEADER, rows)}"
    )
    return EnvmapFigure(payload, text, {"rendered": rendered, "renders": renders, "shown": shown})


def plot_fig11(result: EnvmapFigure):  # -> matplotlib.figure.Figure
    """Top: the rendered up face's s1/s0, s2/s0, and each shown method's round trip of it.
    Bottom: the zenith render, and each method's up/side seam view (all in [−1, 1])."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 5))
    axes = fig.subplots(2, 6)
    up = result.arrays["rendered"][0]
    zenith = result.arrays["renders"][3]
    for k in (1, 2):
        stokes_ratio_image(axes[0, k - 1], up, k, f"original up face s{k}/s0")
        stokes_ratio_image(axes[1, k - 1], zenith, k, f"Mitsuba zenith view s{k}/s0")
    # The methods' maps are divided by the reference s0 (the original face, the render).
    s0_up = np.maximum(up[..., 0].mean(-1), 1e-6)
    s0_zenith = np.maximum(zenith[..., 0].mean(-1), 1e-6)
    for c, label in enumerate(_SHOWN):
        back, seam = result.arrays["shown"][label]
        for k in (1, 2):
            col = 2 + 2 * c + k - 1
            face, view = back[0][..., k].mean(-1) / s0_up, seam[1][..., k].mean(-1) / s0_zenith
            signed_image(axes[0, col], face, 1, f"{label}: up face s{k}/s0")
            signed_image(axes[1, col], view, 1, f"{label}: seam view s{k}/s0")
    fig.tight_layout()
    return fig
