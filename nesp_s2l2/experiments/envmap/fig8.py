"""Paper Fig. 8: a cubemap downsampled ×4 and upsampled back, cubemap-frame vs S2L2 interpolation.

Both steps resample cubemap → cubemap on the sphere (neighbours across face seams). The
conventional method interpolates the Stokes parameters in the cubemap frame field (the
Mitsuba camera frames of the faces, ``method="frame"``: source and destination field are the
same); S2L2 interpolates the frame-free parameters. Errors against the original, over all
pixels and within 2 pixels of a face seam (:func:`run_fig8`), and crops (:func:`plot_fig8`):
perspective views looking across seams (a vertical seam, an up/side seam, a cube corner), all
displayed with the same S2L2 projection so that differences come from the cube → cube
resampling only.
"""

from __future__ import annotations

import numpy as np

from nesp_s2l2.envmap import PerspectiveCamera, resample
from nesp_s2l2.experiments.envmap.common import (
    EnvmapFigure,
    cube_seam_mask,
    markdown_table,
    rmse,
    stokes_ratio_image,
)

__all__ = ["METHODS", "CROPS", "down_up", "run_fig8", "plot_fig8"]

#: (method, label) compared.
METHODS = (("frame", "cubemap frame"), ("s2l2", "S2L2"), ("s2l2_renorm", "S2L2 renorm."))
#: (name, camera) of the crops, all looking across seams.
CROPS = (
    ("vertical seam", PerspectiveCamera((1.0, 1.0, 0.1), (0, 0, 1), 40.0, 96, 96)),
    ("up/side seam", PerspectiveCamera((0.1, 1.0, 1.0), (0, 0, 1), 40.0, 96, 96)),
    ("cube corner", PerspectiveCamera((1.0, 1.0, 1.0), (0, 0, 1), 40.0, 96, 96)),
)
_SHOWN = ("original", "cubemap frame", "S2L2")


def down_up(cube: np.ndarray, method: str, factor: int = 4) -> np.ndarray:
    """``(6, n, n, C, 4)`` cube → faces ``n // factor`` → back to ``n``, both with ``method``."""
    n = cube.shape[1]
    small = resample(cube, "cubemap", "cubemap", n // factor, method)
    return np.asarray(resample(small, "cubemap", "cubemap", n, method))


def run_fig8(sources: dict[str, np.ndarray], crop_source: str) -> EnvmapFigure:
    """Down/up errors of every method on every ``(6, n, n, C, 4)`` source cube.

    ``arrays`` holds, for ``crop_source``, the original (``"original"``) and each method's
    down/up cube (by label), for :func:`plot_fig8`.
    """
    if crop_source not in sources:
        raise ValueError(f"crop_source: {crop_source!r} is not a source ({sorted(sources)})")
    payload: dict = {}
    rows = []
    crops: dict[str, np.ndarray] = {"original": sources[crop_source]}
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
            rows.append([sname, label, *err.values()])
            if sname == crop_source:
                crops[label] = up
    table = markdown_table(
        ["cube", "method", "s0 RMSE", "(s1,s2) RMSE", "… within 2 px of seams", "… interior"],
        rows,
    )
    text = (
        "Downsample ×4 then upsample, error vs the original "
        f"(Stokes in the cubemap frames):\n\n{table}"
    )
    return EnvmapFigure(payload, text, crops)


def plot_fig8(result: EnvmapFigure):  # -> matplotlib.figure.Figure
    """Rows: the :data:`CROPS`; columns: s1/s0 and s2/s0 of the original, cubemap-frame and
    S2L2 down/up cubes, each seen through the same S2L2 projection."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 6.6))
    axes = fig.subplots(len(CROPS), 2 * len(_SHOWN))
    for r, (cname, cam) in enumerate(CROPS):
        for c, label in enumerate(_SHOWN):
            view = np.asarray(resample(result.arrays[label], "cubemap", cam, None, "s2l2_renorm"))
            for k in (1, 2):
                title = f"{cname}: {label}, s{k}/s0"
                stokes_ratio_image(axes[r, 2 * c + k - 1], view, k, title)
    fig.tight_layout()
    return fig
