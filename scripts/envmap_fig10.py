"""Fig. 10: time and error of the PSH frequency-domain baseline at several orders vs S2L2.

Cubemap 64² → equirect (res × 2res) of the analytic sky, measured in ONE run (same machine,
same load): wall time of ``resample`` and the RMSE of the polarizer intensity ½(s0 + s1) (the
Fig. 9(c) quantity) and of (s1, s2) against the exact sky. Two skies: the plain Rayleigh
sky — band-limited (l ≤ 2), the best case for PSH — and the same sky over an unpolarized
ground, discontinuous at the horizon like a real environment map.

    python scripts/envmap_fig10.py [--res 128] [--orders 4,8,16,24,32,48]

Writes results/envmap/fig10.{json,md} and docs/figures/envmap_fig10.png. Timing: torch on one
thread, the best of a few runs of each method, as wall time and as process CPU time (less
sensitive to other jobs on a shared CPU); compare ratios within one run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from envmap_common import markdown_table, rmse, save_figure, timed, write_results  # noqa: E402

from nesp_s2l2.envmap import polarizer_intensity, resample, sky_map  # noqa: E402

GROUND = (0.3, 0.25, 0.2)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--res", type=int, default=128)
    parser.add_argument("--orders", default="4,8,16,24,32,48")
    args = parser.parse_args(argv)
    orders = [int(v) for v in args.orders.split(",")]
    torch.set_num_threads(1)
    res = args.res
    methods = [("frame", {}, "θφ frame"), ("s2l2", {}, "S2L2"), ("s2l2_renorm", {}, "S2L2 renorm.")]
    methods += [("psh", {"order": L}, f"PSH L={L}") for L in orders]
    payload: dict = {"res": res, "skies": {}}
    rows = []
    for sky_name, ground in (("sky over ground", GROUND), ("plain sky (band-limited)", None)):
        src = sky_map("cubemap", 64, ground=ground)
        exact = sky_map("equirect", res, ground=ground).numpy()
        exact_pol = polarizer_intensity(exact)
        results = {}
        for method, kw, label in methods:
            repeat = 1 if method == "psh" and kw["order"] > 16 else 3
            cpu0 = time.process_time()
            out, sec = timed(
                lambda m=method, k=kw, s=src: resample(s, "cubemap", "equirect", res, m, **k),
                repeat,
            )
            cpu = (time.process_time() - cpu0) / repeat
            out = out.numpy()
            results[label] = {
                "seconds": sec,
                "cpu_seconds": cpu,
                "polarizer_rmse": rmse(polarizer_intensity(out), exact_pol),
                "s12_rmse": rmse(out[..., 1:3], exact[..., 1:3]),
            }
            r = results[label]
            rows.append(
                [sky_name, label, f"{sec:.2f}", f"{cpu:.2f}", r["polarizer_rmse"], r["s12_rmse"]]
            )
            print(sky_name, label, f"{sec:.2f} s", f"{r['polarizer_rmse']:.3g}", flush=True)
        payload["skies"][sky_name] = results
    table = markdown_table(
        ["sky", "method", "wall (s)", "CPU (s)", "polarizer RMSE", "(s1,s2) RMSE"], rows
    )
    write_results(
        "fig10",
        payload,
        f"Cubemap 64² → equirect {res}x{2 * res}, one run on the shared CPU:\n\n{table}",
    )

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, (sky_name, results) in zip(axes, payload["skies"].items(), strict=True):
        psh = [(v["cpu_seconds"], v["polarizer_rmse"], k) for k, v in results.items() if "PSH" in k]
        ax.plot([p[0] for p in psh], [p[1] for p in psh], "o-", color="tab:purple", label="PSH")
        for t, e, k in psh:
            ax.annotate(k.split()[1], (t, e), textcoords="offset points", xytext=(4, 4), fontsize=7)
        for label, marker, colour in (
            ("S2L2", "*", "tab:green"),
            ("S2L2 renorm.", "P", "tab:olive"),
            ("θφ frame", "s", "tab:red"),
        ):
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
    save_figure(fig, "envmap_fig10")
    return 0


if __name__ == "__main__":
    sys.exit(main())
