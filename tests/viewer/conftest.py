"""Fixtures of the viewer tests: two small trained runs (S2L2 and Duff heads) on the analytic
scene, whose level test cameras see the horizon, so the Duff plane (the Duff head's seam)
crosses their images; and a headless Chromium tab driven over the DevTools protocol."""

from __future__ import annotations

import base64
import importlib.util
import json
import os
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.train.config import config_from_dict
from nesp_s2l2.train.runs import load_run
from nesp_s2l2.train.trainer import Trainer
from nesp_s2l2.viewer.panels import ViewerRun

TINY = {
    "name": "viewer_test",
    "model": {
        "head": "s2l2",
        "pos_frequencies": 4,
        "dir_frequencies": 2,
        "width": 32,
        "depth": 2,
        "skip": 1,
        "view_width": 32,
        "background_width": 16,
        "background_depth": 1,
    },
    "sampler": {"num_samples": 16, "warmup_samples": 8, "occupancy": False},
    "train": {
        "steps": 40,
        "batch_rays": 256,
        "lr": 1e-2,
        "lr_final": 2e-3,
        "seed": 0,
        "device": "cpu",
        "eval_every": 0,
        "checkpoint_every": 0,
        "log_every": 10,
        "bare_mlp_every": 0,
    },
    "eval": {"max_views": 1, "chunk": 4096},
}


def tiny_config(head: str):
    values = {**TINY, "model": {**TINY["model"], "head": head}}
    return config_from_dict(values, f"viewer test ({head})")


@pytest.fixture(scope="session")
def scene():
    """16×16 analytic views: train ring at elevations 0°, ±15°; level test cameras."""
    return analytic_scene(size=16, train_azimuths=8, test_azimuths=(22.0, 113.0))


@pytest.fixture(scope="session")
def trained_runs(tmp_path_factory, scene) -> list[ViewerRun]:
    """The two runs as nesp-view loads them (:func:`load_run`), S2L2 first.

    ``NESP_VIEWER_RUNS=<s2l2 run>,<duff run>`` checks two existing run folders instead (e.g. the
    seam demo's; with ``NESP_VIEWER_FIGURE=<png>`` the browser test saves the page there, as
    for docs/figures/viewer.png)."""
    given = os.environ.get("NESP_VIEWER_RUNS")
    if given:
        runs, dataset = [], None
        for run_dir in given.split(","):
            _, model, dataset = load_run(run_dir, "cpu", dataset)
            runs.append(ViewerRun(Path(run_dir).name, model, dataset))
        return runs
    root = tmp_path_factory.mktemp("viewer_runs")
    runs = []
    for head in ("s2l2", "duff"):
        Trainer(tiny_config(head), root / head, dataset=scene, progress=False).train()
        _, model, dataset = load_run(root / head, "cpu", scene)
        runs.append(ViewerRun(head, model, dataset))
    return runs


CHROMIUM = "/usr/bin/chromium"  # Debian's package: apt-get install chromium
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    # WebGL without a GPU: ANGLE on SwiftShader (the page's three.js view needs WebGL)
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
)


def need(found: bool, what: str) -> None:
    """Skip naming ``what`` when it is missing; under CI (``CI`` set, not 0/false) fail."""
    if found:
        return
    if os.environ.get("CI", "").lower() not in ("", "0", "false"):
        pytest.fail(f"{what} is missing (CI installs it; see docs/viewer.md)")
    pytest.skip(f"{what} is missing (see docs/viewer.md, 'Tests')")


class Page:
    """One headless Chromium tab driven over the Chrome DevTools Protocol (its JSON
    websocket API, https://chromedevtools.github.io/devtools-protocol/): navigate, evaluate
    JavaScript, mouse events, screenshots."""

    def __init__(self, user_data_dir: Path, width: int = 1400, height: int = 900) -> None:
        from websockets.sync.client import connect

        self.process = subprocess.Popen(
            [
                CHROMIUM,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={user_data_dir}",
                "--remote-debugging-port=0",
                f"--window-size={width},{height}",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        port_file = user_data_dir / "DevToolsActivePort"
        end = time.monotonic() + 60
        while not (port_file.is_file() and len(port_file.read_text().split()) >= 2):
            if time.monotonic() > end or self.process.poll() is not None:
                self.close()
                raise RuntimeError("chromium did not start its DevTools endpoint")
            time.sleep(0.1)
        port = port_file.read_text().split()[0]
        targets = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list").read())
        url = next(t["webSocketDebuggerUrl"] for t in targets if t["type"] == "page")
        self.ws = connect(url, max_size=None, open_timeout=30)
        self._id = 0
        self.send(
            "Emulation.setDeviceMetricsOverride",
            width=width,
            height=height,
            deviceScaleFactor=1,
            mobile=False,
        )

    def send(self, method: str, **params):
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            reply = json.loads(self.ws.recv(timeout=60))
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def evaluate(self, expression: str):
        result = self.send("Runtime.evaluate", expression=expression, returnByValue=True)
        return result.get("result", {}).get("value")

    def goto(self, url: str, timeout: float = 60.0) -> None:
        self.send("Page.navigate", url=url)
        end = time.monotonic() + timeout
        while self.evaluate("document.readyState") != "complete":
            if time.monotonic() > end:
                raise TimeoutError(f"{url} did not load")
            time.sleep(0.2)

    def drag(self, x0: float, y0: float, x1: float, y1: float, steps: int = 8) -> None:
        """A left-button drag (the viewer's orbit)."""
        mouse = "Input.dispatchMouseEvent"
        self.send(mouse, type="mouseMoved", x=x0, y=y0)
        self.send(mouse, type="mousePressed", x=x0, y=y0, button="left", buttons=1, clickCount=1)
        for i in range(1, steps + 1):
            x, y = x0 + (x1 - x0) * i / steps, y0 + (y1 - y0) * i / steps
            self.send(mouse, type="mouseMoved", x=x, y=y, button="left", buttons=1)
            time.sleep(0.03)
        self.send(mouse, type="mouseReleased", x=x1, y=y1, button="left", buttons=0, clickCount=1)

    def click_label(self, text: str) -> None:
        """A mouse click on the centre of the form control labelled ``text``."""
        rect = self.evaluate(
            "JSON.stringify((() => { const l = Array.from(document.querySelectorAll('label'))"
            f".find(l => l.textContent.trim() == {json.dumps(text)}); if (!l) return null;"
            " const r = document.getElementById(l.htmlFor).getBoundingClientRect();"
            " return [r.x + r.width / 2, r.y + r.height / 2]; })())"
        )
        found = json.loads(rect or "null")
        if not found:
            raise AssertionError(f"no control labelled {text!r} on the page")
        x, y = found
        mouse = "Input.dispatchMouseEvent"
        self.send(mouse, type="mouseMoved", x=x, y=y)
        self.send(mouse, type="mousePressed", x=x, y=y, button="left", buttons=1, clickCount=1)
        self.send(mouse, type="mouseReleased", x=x, y=y, button="left", buttons=0, clickCount=1)

    def screenshot(self) -> np.ndarray:
        """``(H, W, 3)`` uint8 of the viewport."""
        import imageio.v3 as iio

        data = self.send("Page.captureScreenshot", format="png")["data"]
        return np.asarray(iio.imread(base64.b64decode(data), extension=".png"))[..., :3]

    def close(self) -> None:
        if getattr(self, "ws", None) is not None:
            self.ws.close()
        self.process.terminate()
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            self.process.kill()


@pytest.fixture
def browser_page(tmp_path):
    """A headless Chromium tab (skips, or fails under CI, when Chromium or viser is missing)."""
    need(Path(CHROMIUM).is_file(), f"Chromium ({CHROMIUM}, Debian package 'chromium')")
    need(importlib.util.find_spec("viser") is not None, "viser (pip install -e '.[viewer]')")
    page = Page(tmp_path / "chromium_profile")
    yield page
    page.close()
