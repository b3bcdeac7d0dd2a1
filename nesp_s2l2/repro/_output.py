"""Deprecated location: the atomic writers live in :mod:`nesp_s2l2.io.atomic`."""

from nesp_s2l2.io.atomic import save_figure_atomic, write_text_atomic

__all__ = ["save_figure_atomic", "write_text_atomic"]
