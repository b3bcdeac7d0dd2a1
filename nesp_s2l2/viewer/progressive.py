"""Progressive rendering on a worker thread: the latest requested camera is rendered at each of
its levels in turn (coarse first); a newer request abandons the rest of the older one's levels,
so a moving camera gets coarse frames quickly and a resting one gets refined (the render state
machine of nerfstudio's viewer, nerfstudio/viewer/render_state_machine.py, works the same way:
low resolution while moving, high once static)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["RenderJob", "ProgressiveRenderer"]


@dataclass
class RenderJob:
    """One camera to show: ``levels`` (e.g. Views of increasing size), rendered in order."""

    levels: list[Any]
    settings: Any = None


class ProgressiveRenderer:
    """Renders :class:`RenderJob` levels on a daemon thread.

    Args:
        render: ``render(job, level_item) -> frame``.
        publish: ``publish(frame, level_index, seconds)`` after each level that is still
            current when it finishes (``seconds``: that level's render time).
        on_error: ``on_error(exc)`` when a render raises (the thread goes on).
    """

    def __init__(
        self,
        render: Callable[[RenderJob, Any], Any],
        publish: Callable[[Any, int, float], None],
        on_error: Callable[[BaseException], None] | None = None,
    ) -> None:
        self._render, self._publish, self._on_error = render, publish, on_error
        self._cond = threading.Condition()
        self._job: RenderJob | None = None
        self._generation = 0
        self._closed = False
        self._busy = False
        self._thread = threading.Thread(target=self._loop, name="nesp-view-render", daemon=True)
        self._thread.start()

    def request(self, job: RenderJob) -> None:
        """Render ``job`` next, dropping what is left of the previous one."""
        with self._cond:
            self._job = job
            self._generation += 1
            self._cond.notify_all()

    def wait_idle(self, timeout: float = 30.0) -> bool:
        """Block until every requested level is done (True) or ``timeout`` seconds pass."""
        end = time.monotonic() + timeout
        with self._cond:
            while self._job is not None or self._busy:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
        return True

    def close(self, timeout: float = 10.0) -> None:
        """Stop the thread after the level it is rendering."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._thread.join(timeout)

    def _current(self, generation: int) -> bool:
        with self._cond:
            return generation == self._generation and not self._closed

    def _loop(self) -> None:
        while True:
            with self._cond:
                while self._job is None and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                job, generation = self._job, self._generation
                self._job = None
                self._busy = True
            try:
                for index, item in enumerate(job.levels):
                    if not self._current(generation):
                        break
                    start = time.perf_counter()
                    frame = self._render(job, item)
                    seconds = time.perf_counter() - start
                    if not self._current(generation):
                        break
                    self._publish(frame, index, seconds)
            except Exception as exc:  # a failed frame must not end the viewer
                if self._on_error is not None:
                    self._on_error(exc)
            finally:
                with self._cond:
                    self._busy = False
                    self._cond.notify_all()
