"""nesp-view in a real browser (headless Chromium over the DevTools protocol), with two small
trained runs (S2L2, Duff) on the analytic scene: the page shows the panels, at a dataset pose
the images are nesp-render's, the Duff panels jump at the Duff plane where the S2L2 ones do
not, the seam overlay toggles, and a camera move made in the page brings new frames."""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from nesp_s2l2.eval.export import render_split
from nesp_s2l2.io.exr import read_stokes_exr
from nesp_s2l2.viewer.panels import SEAM_COLOUR, seam_boundary

PANEL = 128  # ViewerApp's default panel_height
GAP = 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _shown_image(page, frame, timeout: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """(the page's panel image scaled back to the frame's size, the screenshot's pixels of
    it as shown), once the page shows ``frame``: the <img> as large as ``frame.image``."""
    h, w = frame.image.shape[:2]
    end = time.monotonic() + timeout
    found, diff = [], None
    while True:
        rect = page.evaluate(
            "JSON.stringify(Array.from(document.images).filter(i => i.naturalWidth == "
            f"{w} && i.naturalHeight == {h}).map(i => {{const r = i.getBoundingClientRect();"
            " return [r.x, r.y, r.width, r.height]}))"
        )
        found = json.loads(rect or "[]")
        if found:
            x, y, rw, rh = found[-1]
            shot = page.screenshot()
            crop = shot[round(y) : round(y + rh), round(x) : round(x + rw)]
            rows = np.clip(((np.arange(h) + 0.5) * crop.shape[0] / h).astype(int), 0, None)
            cols = np.clip(((np.arange(w) + 0.5) * crop.shape[1] / w).astype(int), 0, None)
            shown = crop[rows][:, cols]
            # fraction of pixels shown in another colour than the frame has
            diff = float((np.abs(shown.astype(int) - frame.image).sum(-1) > 24).mean())
            if diff < 1e-3:
                return shown, crop
        if time.monotonic() > end:
            raise AssertionError(
                f"the page does not show frame {frame.number} (images of its size: {found}, "
                f"fraction of other pixels {diff})"
            )
        time.sleep(0.3)


def _panel(image: np.ndarray, row: int, col: int, width: int) -> np.ndarray:
    y, x = row * (PANEL + GAP), col * (width + GAP)
    return image[y : y + PANEL, x : x + width].astype(float)


def _row_jumps(panel: np.ndarray, render_rows: int) -> np.ndarray:
    """Mean |colour change| between the centres of render rows k−1 and k, k = 1 … h−1."""
    step = PANEL / render_rows
    centres = ((np.arange(render_rows) + 0.5) * step).astype(int)
    lines = panel[centres]
    return np.abs(np.diff(lines, axis=0)).mean(axis=(1, 2))


@pytest.mark.slow
def test_viewer_in_a_browser(trained_runs, browser_page, tmp_path):
    check_viewer_in_browser(trained_runs, browser_page, tmp_path)


def check_viewer_in_browser(trained_runs, browser_page, tmp_path: Path) -> None:
    from nesp_s2l2.viewer.app import ViewerApp

    app = ViewerApp(trained_runs, "127.0.0.1", _free_port(), levels=(32, 64))
    try:
        browser_page.goto(f"http://127.0.0.1:{app.port}/")
        first = app.wait_for_frame(0, 120)
        assert first is not None, "no frame reached the page"
        # the page opens at the first test view, a level camera: the seam crosses it
        assert first.dataset_view and first.view.name == "test_000"

        # at a dataset pose the images are nesp-render's (eval.export.render_split)
        for run, rendered in zip(trained_runs, first.rendered, strict=True):
            out = tmp_path / f"render_{run.name}"
            render_split(run.model, run.dataset, "test", out)
            exr = torch.as_tensor(read_stokes_exr(out / "test_000.exr"))
            torch.testing.assert_close(rendered["stokes"], exr, atol=1e-6, rtol=1e-5)

        shown, _ = _shown_image(browser_page, first)
        size = first.view.height
        width = round(PANEL * first.view.width / size)
        # the image panels are not blank: every panel of both runs varies
        for row in (0, 1):
            for col in range(5):
                assert _panel(shown, row, col, width).std() > 2.0, (row, col)

        # S2L2 and Duff differ where the seam is: AoLP, s1/s0, s2/s0 of the Duff run jump
        # across the Duff plane (between the render rows on either side of it), S2L2's not
        edge = seam_boundary(first.rendered[0]["directions"], size, 1)
        seam = int(np.nonzero(edge[:, 0])[0][0])  # first render row below the plane
        jumps = {
            row: sum(_row_jumps(_panel(shown, row, col, width), size) for col in (2, 3, 4))
            for row in (0, 1)
        }
        s2l2_seam, duff_seam = jumps[0][seam - 1], jumps[1][seam - 1]
        duff_away = np.median(np.delete(jumps[1], seam - 1))
        print(f"seam jumps: duff {duff_seam:.1f} (away {duff_away:.1f}), s2l2 {s2l2_seam:.1f}")
        assert duff_seam > 3 * duff_away and duff_seam > 2 * s2l2_seam

        # the seam overlay toggle (a checkbox in the page) draws the Duff plane
        browser_page.click_label("Duff-plane seam overlay")
        overlaid = app.wait_for_frame(first.number, 60)
        while overlaid is not None and not (overlaid.image == SEAM_COLOUR).all(-1).any():
            overlaid = app.wait_for_frame(overlaid.number, 60)
        assert overlaid is not None and overlaid.view.name == "test_000"
        _, crop = _shown_image(browser_page, overlaid)
        green = np.nonzero((np.abs(crop.astype(int) - SEAM_COLOUR).sum(-1) < 90).mean(1) > 0.3)[0]
        line = seam * PANEL / size * crop.shape[0] / overlaid.image.shape[0]  # first run's row
        assert len(green) and abs(green[0] - line) <= 2, (green, line)
        figure = os.environ.get("NESP_VIEWER_FIGURE")
        if figure:
            from nesp_s2l2 import viz

            viz.save_png(Path(figure), browser_page.screenshot())

        # a camera move made in the page (an orbit drag) brings new, coarse-first frames
        before = overlaid.number
        browser_page.drag(300, 450, 380, 480)
        moved = app.wait_for_frame(before, 60)
        while moved is not None and moved.dataset_view:  # frames asked for before the drag
            moved = app.wait_for_frame(moved.number, 60)
        assert moved is not None and moved.level == 0  # the coarse level comes first
        moved_c2w, first_c2w = moved.view.c2w.double(), first.view.c2w.double()  # any dtype
        assert not torch.allclose(moved_c2w, first_c2w, atol=1e-3)
        refined = moved
        while refined is not None and refined.level < refined.levels - 1:
            refined = app.wait_for_frame(refined.number, 60)
        assert refined is not None and refined.view.width > moved.view.width
        latest = refined  # the page shows the last frame once the camera rests
        while (later := app.wait_for_frame(latest.number, 3)) is not None:
            latest = later
        _shown_image(browser_page, latest)
        times = {k: round(v, 3) for s in app.sessions.values() for k, v in s.times.items()}
        print(f"frame times (s) by size: {times}")
        assert all(not s.errors for s in app.sessions.values())
    finally:
        app.stop()
