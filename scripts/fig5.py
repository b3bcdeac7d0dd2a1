#!/usr/bin/env python3
"""Reproduce the paper's Fig. 5: two one-parameter motions of a polarized ray (Eq. 22).

Plots (s1, s2) in the θφ and Duff frame fields and the S2L2 parameters r1..r10 along both
motions, prints the largest jump between consecutive samples per representation and motion,
and writes ``fig5.png`` and ``fig5_jumps.md`` to ``--out``.

    python scripts/fig5.py --out results/fig5 --samples 2000
"""

from __future__ import annotations

import argparse

from nesp_s2l2.experiments.fig5 import jump_table, run_fig5, write_fig5


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--out", default="results/fig5", help="output folder (default: %(default)s)"
    )
    parser.add_argument(
        "--samples", type=int, default=2000, help="samples of λ per motion (default: %(default)s)"
    )
    args = parser.parse_args(argv)
    result = run_fig5(args.samples)
    print(jump_table(result))
    for kind, path in write_fig5(result, args.out).items():
        print(f"wrote {kind}: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
