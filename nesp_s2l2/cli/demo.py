"""``nesp-s2l2``: demonstrations of the S2L2 representation (paper Sections 4.3 and 5.1).

``nesp-s2l2 rf-demo [...]`` is the project's main job: the polarimetric radiance-field seam
demo of :mod:`nesp_s2l2.experiments.seam_demo` (dataset → S2L2 and Duff heads → renders →
metrics table);
its arguments are passed through (``nesp-s2l2 rf-demo --help``).

``nesp-s2l2 demo`` runs small, fast versions of the paper's Fig. 5 (one-parameter motions: the
θφ and Duff frame fields jump, S2L2 is continuous) and Fig. 6(c) (interpolating two Stokes
vectors under many world poses: frame fields depend on the pose, S2L2 does not), writes PNGs
and markdown tables into ``--out`` and prints the tables.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from nesp_s2l2.cli._args import positive_int

DEMO_DELTAS = (30.0, 90.0)

DEMO_EPILOG = """\
outputs (in --out):
  fig5.png, fig5_jumps.md   Fig. 5: (s1, s2) in the θφ / Duff frames and S2L2 r1..r10 along
                            the two motions of Eq. 22; largest jump between samples
  fig6c.png, fig6c.md       Fig. 6(c): mean and std over world poses of the interpolated
                            (s1, s2) for θφ, Duff, Mitsuba-camera frames, S2L2, renormalized
                            S2L2, against parallel transport (1, 0)
  demo.md                   both tables

The full-size reproductions are scripts/fig5.py and scripts/fig6c.py (20,000 poses);
`nesp-s2l2 demo --poses 20000` gives the paper's pose count here too (a few seconds).
"""


def _pose_grid(num_poses: int) -> tuple[int, int]:
    """Split a pose count into (Fibonacci axes, angles per axis) ≈ 2:1, as the paper's 200×100."""
    num_dirs = max(1, round(math.sqrt(2 * num_poses)))
    return num_dirs, max(1, round(num_poses / num_dirs))


def run_demo(out: Path, num_poses: int, num_samples: int, deltas: Sequence[float]) -> str:
    """Run both reproductions, write their files into ``out``; returns the summary markdown."""
    from nesp_s2l2.experiments.fig5 import jump_table, run_fig5, write_fig5
    from nesp_s2l2.experiments.fig6c import markdown_table, run_fig6c, write_fig6c
    from nesp_s2l2.io.atomic import write_text_atomic

    start = time.perf_counter()
    fig5 = run_fig5(num_samples)
    write_fig5(fig5, out)
    num_dirs, num_angles = _pose_grid(num_poses)
    fig6c = [run_fig6c(d, num_dirs, num_angles) for d in deltas]
    write_fig6c(fig6c, out)
    summary = (
        "# S2L2 demonstration\n\n"
        "## Fig. 5: one-parameter motions (Eq. 22)\n\n"
        + jump_table(fig5)
        + "\nS2L2's largest jump equals the step (continuous); the frame fields jump by 2 "
        "(a sign flip of (s1, s2)) on one motion each.\n\n"
        f"## Fig. 6(c): interpolation under {num_dirs}×{num_angles} world poses\n\n"
        + markdown_table(fig6c)
        + f"\nFigures: fig5.png, fig6c.png. Took {time.perf_counter() - start:.1f} s.\n"
    )
    write_text_atomic(out / "demo.md", summary)
    return summary


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="nesp-s2l2",
        description="Frame-free polarized light: demonstrations of the S2L2 representation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    demo = sub.add_parser(
        "demo",
        help="reproduce Fig. 5 and Fig. 6(c) quickly (PNGs + markdown tables)",
        description=__doc__.split("\n\n")[1].replace("``", "'"),
        epilog=DEMO_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    demo.add_argument(
        "--out",
        type=Path,
        default=Path("results/demo"),
        help="output folder, created if missing; files are replaced atomically "
        "(default: %(default)s)",
    )
    demo.add_argument(
        "--poses",
        type=positive_int,
        default=2000,
        metavar="N",
        help="number of world poses for Fig. 6(c), split ≈2:1 into Fibonacci axes × rotation "
        "angles (default: %(default)s; the paper uses 20000)",
    )
    demo.add_argument(
        "--samples",
        type=positive_int,
        default=1000,
        metavar="N",
        help="samples of λ per motion for Fig. 5 (default: %(default)s)",
    )
    demo.add_argument(
        "--delta",
        type=float,
        nargs="+",
        default=list(DEMO_DELTAS),
        metavar="DEG",
        help="angles between the two interpolated rays, degrees in (0, 180) (default: 30 90)",
    )
    sub.add_parser(
        "rf-demo",
        add_help=False,
        help="the radiance-field seam demo: generate the default dataset, train the S2L2 and "
        "Duff heads, render, print the metrics table (see 'nesp-s2l2 rf-demo --help')",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["rf-demo"]:
        from nesp_s2l2.cli.rf_demo import main as rf_demo_main

        return rf_demo_main(argv[1:])
    args = build_parser().parse_args(argv)
    if args.command == "demo":
        if args.samples < 2:
            print("nesp-s2l2 demo: error: --samples must be at least 2", file=sys.stderr)
            return 2
        bad = [d for d in args.delta if not 0.0 < d < 180.0]
        if bad:
            print(f"nesp-s2l2 demo: error: --delta must be in (0, 180), got {bad}", file=sys.stderr)
            return 2
        summary = run_demo(args.out, args.poses, args.samples, args.delta)
        print(summary)
        print(f"wrote {args.out}/fig5.png, fig5_jumps.md, fig6c.png, fig6c.md, demo.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
