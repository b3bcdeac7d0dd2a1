"""The live viewer behind ``nesp-view`` (docs/viewer.md): steer a camera around trained runs
in the browser and see their Stokes panels from that pose.

- :mod:`.poses` — the browser camera (OpenCV axes, vertical field of view) ↔ a :class:`View`,
  nearest dataset view;
- :mod:`.panels` — render a pose for every run (:func:`nesp_s2l2.eval.views.render_view`, the
  code nesp-render runs) and lay out their s0 | DoP | AoLP | s1/s0 | s2/s0 panels, the
  difference of two runs, the nearest ground truth and the Duff-plane overlay;
- :mod:`.progressive` — a coarse image first, finer ones while the camera rests;
- :mod:`.app` — the viser server (needs the ``viewer`` extra).
"""
