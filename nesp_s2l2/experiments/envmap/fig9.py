"""Paper Fig. 9: cubemap → equirect. The top-row check (Sponza + synthetic) and 9(c) polarizer.

(1) Top row (paper Fig. 9(b), purple box): the Sponza up face's centre is s0 = (4, 4, 5),
s1 = (−4, −4, −5). After conversion the equirect's top row must turn (s1, s2) through two full
cycles with norm (4, 4, 5): S2L2 gives 3.999, 3.999, 4.999 in the paper, renormalized S2L2
(4.000, 4.000, 5.000); interpolating in the θφ frame collapses towards 0. Also on a synthetic
cube whose up face is uniformly s1 = (−4, −4, −5) (:func:`top_row`).

(2) Fig. 9(c): intensity behind a longitudinally aligned linear polarizer, ½(s0 + s1) in the
equirect's θφ frames, from the resampled map against the exact analytic Rayleigh sky.
"""

from __future__ import annotations

import math

import numpy as np

from nesp_s2l2.envmap import polarizer_intensity, resample, sky_map
from nesp_s2l2.envmap.sources import uniform_up_cube
from nesp_s2l2.experiments.envmap.common import (
    EnvmapFigure,
    markdown_table,
    rmse,
    signed_image,
    timed,
)

__all__ = ["TOP_ROW_METHODS", "FIG9C_METHODS", "top_row", "top_row_stats", "run_fig9", "plot_fig9"]

#: (method, resample keywords, label) of the top-row check.
TOP_ROW_METHODS = (
    ("frame", {}, "θφ frame (dst)"),
    ("frame", {"frame_field": "duff"}, "Duff frame"),
    ("s2l2", {}, "S2L2"),
    ("s2l2_renorm", {}, "S2L2 renorm."),
)
#: (method, resample keywords, label) of Fig. 9(c).
FIG9C_METHODS = (
    ("frame", {}, "θφ frame (dst)"),
    ("frame", {"frame_field": "src"}, "cubemap frame (src)"),
    ("frame", {"frame_field": "duff"}, "Duff frame"),
    ("s2l2", {}, "S2L2"),
    ("s2l2_renorm", {}, "S2L2 renorm."),
    ("psh", {"order": 8}, "PSH L=8"),
)
_SHOWN = ("θφ frame (dst)", "S2L2")


def top_row(eq: np.ndarray) -> tuple[np.ndarray, float]:
    """Of an equirect ``(H, W, C, 4)``'s top row: ‖(s1, s2)‖ ``(W, C)``, and the number of
    turns (s1, s2) of the last colour makes along it (closed back to column 0)."""
    top = eq[0]  # (W, C, 4)
    norm = np.hypot(top[..., 1], top[..., 2])
    angle = np.unwrap(np.arctan2(top[:, -1, 2], top[:, -1, 1]))
    closing = np.angle(np.exp(1j * (angle[0] - angle[-1])))
    return norm, float((angle[-1] - angle[0] + closing) / (2 * math.pi))


def top_row_stats(eq: np.ndarray) -> dict:
    """:func:`top_row` summarized: mean and min of the norm per colour, and the turns."""
    norm, turns = top_row(eq)
    return {
        "norm_mean": [round(float(v), 4) for v in norm.mean(0)],
        "norm_min": [round(float(v), 4) for v in norm.min(0)],
        "turns": round(turns, 3),
    }


def _triple(values: list[float]) -> str:
    return "(" + ", ".join(f"{v:.4f}" for v in values) + ")"


def run_fig9(sponza: np.ndarray, res: int) -> EnvmapFigure:
    """The top-row check on ``sponza`` ``(6, 64, 64, 3, 4)`` and the synthetic cube, and 9(c)
    on the 64² sky cube, both into a ``res × 2 res`` equirect.

    ``arrays``: ``"sponza"`` (label → Sponza equirect), ``"exact_pol"`` (the exact sky's
    polarizer intensity ``(res, 2 res, 3)``), ``"pol"`` (label → the resampled sky's).
    """
    payload: dict = {"res": res, "top_row": {}, "fig9c": {}}
    rows = []
    sources = {"Sponza (PSH data)": sponza, "synthetic up face": uniform_up_cube(64).numpy()}
    equirects = {}
    for sname, cube in sources.items():
        for method, kw, label in TOP_ROW_METHODS:
            eq = np.asarray(resample(cube, "cubemap", "equirect", res, method, **kw))
            st = top_row_stats(eq)
            payload["top_row"][f"{sname} / {label}"] = st
            rows.append(
                [sname, label, _triple(st["norm_mean"]), _triple(st["norm_min"]), st["turns"]]
            )
            if cube is sponza:
                equirects[label] = eq
    table1 = markdown_table(
        ["source", "method", "top-row ‖(s1,s2)‖ mean (R,G,B)", "min", "turns"], rows
    )

    # Fig. 9(c): polarizer intensity against the exact sky.
    src = sky_map("cubemap", 64)
    exact = sky_map("equirect", res).numpy()
    exact_pol = polarizer_intensity(exact)  # (H, W, C)
    rows2, images = [], {}
    for method, kw, label in FIG9C_METHODS:
        out, sec = timed(lambda m=method, k=kw: resample(src, "cubemap", "equirect", res, m, **k))
        out = out.numpy()
        pol = polarizer_intensity(out)
        err = {
            "polarizer_rmse": rmse(pol, exact_pol),
            "s12_rmse": rmse(out[..., 1:3], exact[..., 1:3]),
            "polar_caps_rmse": rmse(pol[: res // 8], exact_pol[: res // 8]),
            "seconds": sec,
        }
        payload["fig9c"][label] = err
        rows2.append(
            [label, err["polarizer_rmse"], err["polar_caps_rmse"], err["s12_rmse"], f"{sec:.2f}"]
        )
        images[label] = pol
    table2 = markdown_table(
        ["method", "polarizer RMSE", "top 1/8 rows", "(s1,s2) RMSE", "time (s)"], rows2
    )
    text = (
        f"Top row of the equirect ({res}x{2 * res}) from the 64² cubemap:\n\n{table1}\n\n"
        f"Fig. 9(c), Rayleigh sky (cube 64² → equirect {res}x{2 * res}), polarizer "
        f"½(s0 + s1) in the θφ frame against the exact sky:\n\n{table2}"
    )
    return EnvmapFigure(payload, text, {"sponza": equirects, "exact_pol": exact_pol, "pol": images})


def plot_fig9(result: EnvmapFigure):  # -> matplotlib.figure.Figure
    """Sponza s1, s2 (channel G) and the top row for θφ frame vs S2L2; 9(c)'s exact polarizer
    intensity and the two methods' errors (channel B)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 7.2))
    axes = fig.subplots(3, 3)
    for r, label in enumerate(_SHOWN):
        eq = result.arrays["sponza"][label]
        for c, k in enumerate((1, 2)):
            signed_image(axes[r, c], eq[..., 1, k], 0.25, f"Sponza {label}: s{k} (G, ±0.25)")
        ax = axes[r, 2]
        ax.plot(eq[0, :, 2, 1], label="s1 (B)")
        ax.plot(eq[0, :, 2, 2], label="s2 (B)")
        ax.plot(np.hypot(eq[0, :, 2, 1], eq[0, :, 2, 2]), "k--", label="norm")
        ax.set_ylim(-5.5, 5.5)
        ax.set_title(f"top row, {label}", fontsize=8)
        ax.legend(fontsize=6, loc="lower right")
    exact_pol = result.arrays["exact_pol"]
    scale = float(np.abs(exact_pol[..., 2]).max())
    axes[2, 0].imshow(exact_pol[..., 2], cmap="magma", vmin=0, vmax=scale)
    axes[2, 0].set_title("9(c) exact polarizer intensity, sky (B)", fontsize=8)
    axes[2, 0].set_xticks([])
    axes[2, 0].set_yticks([])
    for c, label in enumerate(_SHOWN, start=1):
        e = result.payload["fig9c"][label]["polarizer_rmse"]
        signed_image(
            axes[2, c],
            (result.arrays["pol"][label] - exact_pol)[..., 2],
            0.02,
            f"error (B), {label}, RMSE {e:.2e} (±0.02)",
        )
    fig.tight_layout()
    return fig
