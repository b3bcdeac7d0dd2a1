"""Paper Fig. 10: time and error of the PSH frequency-domain baseline at several orders vs S2L2.

Cubemap 64² → equirect (res × 2res) of the analytic sky, measured in ONE run (same machine,
same load): wall time of ``resample`` and the RMSE of the polarizer intensity ½(s0 + s1) (the
Fig. 9(c) quantity) and of (s1, s2) against the exact sky. Two skies: the plain Rayleigh
sky — band-limited (l ≤ 2), the best case for PSH — and the same sky over an unpolarized
ground, discontinuous at the horizon like a real environment map.

Timing: torch on one thread, the best of a few runs of each method (one run for PSH above
L = 16), as wall time and as process CPU time (less sensitive to other jobs on a shared CPU);
compare ratios within one run.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import torch
from tqdm.auto import tqdm

from nesp_s2l2.envmap import polarizer_intensity, resample, sky_map
from nesp_s2l2.experiments.envmap.common import EnvmapFigure, markdown_table, rmse, timed

__all__ = ["GROUND", "DEFAULT_ORDERS", "methods", "run_fig10", "plot_fig10"]

#: RGB albedo of the unpolarized ground under the "sky over ground".
GROUND = (0.3, 0.25, 0.2)
#: PSH orders of the paper-size run.
DEFAULT_ORDERS = (4, 8, 16, 24, 32, 48)
_POINTS = (
    ("S2L2", "*", "tab:green"),
    ("S2L2 renorm.", "P", "tab:olive"),
    ("θφ frame", "s", "tab:red"),
)


def methods(orders: Sequence[int]) -> list[tuple[str, dict, str]]:
    """(method, resample keywords, label): θφ frame, S2L2, S2L2 renorm. and PSH at ``orders``."""
    out = [("frame", {}, "θφ frame"), ("s2l2", {}, "S2L2"), ("s2l2_renorm", {}, "S2L2 renorm.")]
    return out + [("psh", {"order": int(L)}, f"PSH L={L}") for L in orders]


def run_fig10(
    res: int, orders: Sequence[int] = DEFAULT_ORDERS, progress: bool = True
) -> EnvmapFigure:
    """Time and errors of every method on both skies (torch on one thread while it runs).

    Returns an :class:`EnvmapFigure` whose payload is ``{"res", "skies": {sky: {label:
    {"seconds", "cpu_seconds", "polarizer_rmse", "s12_rmse"}}}}``.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        payload: dict = {"res": res, "skies": {}}
        rows = []
        skies = (("sky over ground", GROUND), ("plain sky (band-limited)", None))
        bar = tqdm(total=len(skies) * len(methods(orders)), desc="fig10", disable=not progress)
        for sky_name, ground in skies:
            src = sky_map("cubemap", 64, ground=ground)
            exact = sky_map("equirect", res, ground=ground).numpy()
            exact_pol = polarizer_intensity(exact)
            results = {}
            for method, kw, label in methods(orders):
                bar.set_postfix_str(f"{sky_name}: {label}")
                repeat = 1 if method == "psh" and kw["order"] > 16 else 3
                cpu0 = time.process_time()
                out, sec = timed(
                    lambda m=method, k=kw, s=src: resample(s, "cubemap", "equirect", res, m, **k),
                    repeat,
                )
                cpu = (time.process_time() - cpu0) / repeat
                out = out.numpy()
                r = results[label] = {
                    "seconds": sec,
                    "cpu_seconds": cpu,
                    "polarizer_rmse": rmse(polarizer_intensity(out), exact_pol),
                    "s12_rmse": rmse(out[..., 1:3], exact[..., 1:3]),
                }
                errors = [r["polarizer_rmse"], r["s12_rmse"]]
                rows.append([sky_name, label, f"{sec:.2f}", f"{cpu:.2f}", *errors])
                bar.update()
            payload["skies"][sky_name] = results
        bar.close()
    finally:
        torch.set_num_threads(threads)
    table = markdown_table(
        ["sky", "method", "wall (s)", "CPU (s)", "polarizer RMSE", "(s1,s2) RMSE"], rows
    )
    text = f"Cubemap 64² → equirect {res}x{2 * res}, one run on the shared CPU:\n\n{table}"
    return EnvmapFigure(payload, text)


def plot_fig10(result: EnvmapFigure):  # -> matplotlib.figure.Figure
    """Polarizer RMSE against CPU time per sky: PSH's orders as a curve, the others as points."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 3.8))
    axes = fig.subplots(1, 2)
    for ax, (sky_name, results) in zip(axes, result.payload["skies"].items(), strict=True):
        psh = [(v["cpu_seconds"], v["polarizer_rmse"], k) for k, v in results.items() if "PSH" in k]
        ax.plot([p[0] for p in psh], [p[1] for p in psh], "o-", color="tab:purple", label="PSH")
        for t, e, k in psh:
            ax.annotate(k.split()[1], (t, e), textcoords="offset points", xytext=(4, 4), fontsize=7)
        for label, marker, colour in _POINTS:
            v = results[label]
            ax.plot(v["cpu_seconds"], v["polarizer_rmse"], marker, color=colour, ms=10, label=label)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU time, 1 thread (s)")
        ax.set_ylabel("polarizer-intensity RMSE")
        ax.set_title(sky_name, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
