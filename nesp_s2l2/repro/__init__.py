"""Reproductions of the paper's Sections 4.3 and 5.1 (Fig. 5 and Fig. 6(c)).

Reusable by ``scripts/fig5.py``, ``scripts/fig6c.py``, the ``nesp-s2l2 demo`` CLI and the
tests: :mod:`nesp_s2l2.repro.fig5` (one-parameter motions, jumps, plot) and
:mod:`nesp_s2l2.repro.fig6c` (interpolation under world poses, table, plot). Plots use
matplotlib's object API (no pyplot state, Agg rendering) and every file is written atomically.
"""

from nesp_s2l2.repro.fig5 import Fig5Result, jump_table, run_fig5, write_fig5
from nesp_s2l2.repro.fig6c import Fig6cResult, markdown_table, run_fig6c, write_fig6c

__all__ = [
    "Fig5Result",
    "Fig6cResult",
    "jump_table",
    "markdown_table",
    "run_fig5",
    "run_fig6c",
    "write_fig5",
    "write_fig6c",
]
