"""Progressive rendering: levels in order, a newer camera abandons the older one's levels."""

from __future__ import annotations

import threading
import time

from nesp_s2l2.viewer.progressive import ProgressiveRenderer, RenderJob


def test_newer_request_abandons_older_levels_and_errors_do_not_stop_it():
    published, errors = [], []
    started = threading.Event()

    def render(job, item):
        if item == "boom":
            raise RuntimeError("bad frame")
        started.set()
        time.sleep(0.05)
        return item

    renderer = ProgressiveRenderer(
        render, lambda f, i, s: published.append((f, i)), lambda e: errors.append(str(e))
    )
    try:
        renderer.request(RenderJob(["a0", "a1", "a2", "a3"]))
        assert started.wait(5)
        renderer.request(RenderJob(["b0", "b1"]))
        assert renderer.wait_idle(10)
        # a0 was rendering when b came: it is dropped, not shown late; a1… never rendered
        assert published == [("b0", 0), ("b1", 1)]
        renderer.request(RenderJob(["boom", "never"]))
        assert renderer.wait_idle(10) and errors == ["bad frame"]
        renderer.request(RenderJob(["c0"]))
        assert renderer.wait_idle(10) and published[-1] == ("c0", 0)
    finally:
        renderer.close()
