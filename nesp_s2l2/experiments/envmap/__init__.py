"""The paper's environment-map figures (Sec. 5.3, Figs. 8–12), on :mod:`nesp_s2l2.envmap`.

One module per figure, each with ``run_figN`` (numbers → :class:`~.common.EnvmapFigure`: a
JSON payload and markdown tables) and ``plot_figN`` (a matplotlib ``Figure``, no pyplot):

- :mod:`.fig8`  — cube ×4 down and up, cubemap frame vs S2L2, errors at the seams, crops;
- :mod:`.fig9`  — cube → equirect: the Sponza top row, and 9(c) the polarizer vs the exact sky;
- :mod:`.fig10` — PSH at several orders vs S2L2: time against error, one run;
- :mod:`.fig11` — cube → equirect → perspective views, and against independent renders;
- :mod:`.fig12` — gradient statistics at face boundaries vs one pixel away;
- :mod:`.common` — errors, timing, tables, panels, the Sponza loader, the writer.

Sources are passed in: the Sponza cubemap (:func:`~.common.load_sponza`, vendored at
:data:`~.common.SPONZA_PATTERN`) and, for Figs. 8, 11 and 12, a Mitsuba-rendered cube from
:mod:`data_gen.envmap_render` (this package never imports Mitsuba or ``data_gen``). The
command lines are ``scripts/envmap_fig8.py`` … ``envmap_fig12.py``.
"""
