#!/usr/bin/env python
"""Radiance-field seam demo, the same as ``nesp-s2l2 rf-demo`` (nesp_s2l2.cli.rf_demo):
generate the default dataset if missing, train the S2L2 and Duff heads, render, print a
side-by-side table, save a figure.

    python scripts/demo_rf.py                       # s2l2 + duff, default budget
    python scripts/demo_rf.py --all-heads           # + duff_linear, theta_phi
    python scripts/demo_rf.py train.max_seconds=60  # shorter budget per head
"""

import sys

from nesp_s2l2.cli.rf_demo import main

if __name__ == "__main__":
    sys.exit(main())
