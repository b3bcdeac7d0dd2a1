#!/usr/bin/env python3
"""One-thread timings of the per-ray parts of a training step outside the network, and the
machine's matmul rate (:func:`nesp_s2l2.experiments.step_profile.step_part_timings`: the
grid refresh, the trunk's density, ``sample_rays`` with and without the grid, fused against
unfused compositing). Compare the times only within one run.

    python scripts/bench_step_parts.py --config configs/experiments/demo.yaml
"""

from __future__ import annotations

import argparse

from nesp_s2l2.experiments.step_profile import step_part_timings


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--config", default="configs/experiments/demo.yaml")
    p.add_argument("--repeats", type=int, default=10)
    args = p.parse_args(argv)
    step_part_timings(args.config, args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
