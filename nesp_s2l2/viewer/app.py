"""The viser server of ``nesp-view`` (needs the ``viewer`` extra: ``pip install -e .[viewer]``).

Each browser tab (a viser client) gets its own camera, controls and
:class:`~nesp_s2l2.viewer.progressive.ProgressiveRenderer`: moving the camera renders the
``levels`` (e.g. 32² then 64² pixels at the tab's aspect) in turn; snapping to a dataset
view (the drop-down, or a click on its frustum) renders that view itself, at its size and
intrinsics, which is the image nesp-render writes for it. The panels (:mod:`.panels`) are
shown in the control panel; the first run's s0 also fills the 3-D view behind the frustums.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from nesp_s2l2 import viz
from nesp_s2l2.data.types import View
from nesp_s2l2.viewer.browser_camera import camera_view, level_size, nearest_view, view_pose
from nesp_s2l2.viewer.panels import ViewerRun, frame_image, render_runs
from nesp_s2l2.viewer.progressive import ProgressiveRenderer, RenderJob

__all__ = ["ViewerApp", "ViewerFrame", "ViewerSession", "VIEWER_CAMERA"]

VIEWER_CAMERA = "viewer"  # the name of a free camera's View


@dataclass
class ViewerFrame:
    """One shown frame: the panel image, the renders it came from and their camera."""

    image: np.ndarray  # (H, W, 3) uint8, frame_image
    rendered: list[dict[str, torch.Tensor]]
    view: View
    ground_truth: str | None  # name of the nearest dataset view
    level: int = 0  # index in its camera's levels
    levels: int = 1  # how many levels its camera has
    seconds: float = 0.0
    number: int = 0  # frames shown to this client so far, this one included

    @property
    def dataset_view(self) -> bool:
        """True when the camera was a dataset view's (the image is nesp-render's)."""
        return self.view.name != VIEWER_CAMERA


@dataclass
class _Settings:
    seam: bool
    wavelength_nm: float | None


@dataclass
class ViewerSession:
    """What the viewer shows one browser tab (its latest frame, its frame times)."""

    client_id: int
    frames: int = 0
    latest: ViewerFrame | None = None
    times: dict[str, float] = field(default_factory=dict)  # "WxH" -> last render seconds
    errors: list[str] = field(default_factory=list)


class ViewerApp:
    """Serve ``runs`` on ``host:port`` (viser picks the next free port when it is taken).

    Args:
        runs: one or two runs; the first run's dataset gives the frustums and ground truth.
        levels: progressive sizes, about ``n``² pixels each, coarse first.
        chunk, device: as in nesp-render (:func:`nesp_s2l2.eval.views.render_view`).
        panel_height: display rows of each panel.
        panel_width: width of the control panel that shows them, in browser pixels.
    """

    def __init__(
        self,
        runs: list[ViewerRun],
        host: str = "127.0.0.1",
        port: int = 8080,
        levels: tuple[int, ...] = (32, 64),
        chunk: int = 16384,
        device: torch.device | str = "cpu",
        panel_height: int = 128,
        panel_width: int = 760,
        verbose: bool = False,
    ) -> None:
        import viser

        if not 1 <= len(runs) <= 2:
            raise ValueError(f"runs: the viewer shows one or two runs, got {len(runs)}")
        if not levels or any(n < 1 for n in levels):
            raise ValueError(f"levels: need sizes >= 1, got {list(levels)}")
        self.runs, self.levels, self.chunk, self.device = runs, tuple(levels), chunk, device
        self.panel_height = panel_height
        dataset = runs[0].dataset
        # "split/name": view names need not be unique across splits (Blender's r_0, …)
        self.labelled = {
            f"{split}/{v.name}": v
            for split in sorted(dataset.splits)
            for v in dataset.splits[split]
        }
        self.views = list(self.labelled.values())
        if not self.views:
            raise ValueError(f"{dataset.root}: the dataset has no views")
        self.scored = [v for v in self.views if v.stokes is not None]
        box = torch.as_tensor(dataset.scene_bbox, dtype=torch.float64)
        self.centre = box.mean(0).numpy()
        ranges = [r.wavelength_range() for r in runs if r.wavelength_range() is not None]
        self.wavelengths = (
            (min(r[0] for r in ranges), max(r[1] for r in ranges)) if ranges else None
        )
        self.sessions: dict[int, ViewerSession] = {}
        self._renderers: dict[int, ProgressiveRenderer] = {}
        self._settings: dict[int, _Settings] = {}
        self._lock = threading.Lock()
        self._frame_event = threading.Condition()
        # one untimed frame first: the first render and colour map pay one-off set-up costs
        self._render(RenderJob([self._default()], _Settings(False, None)), self._default())
        self.server = viser.ViserServer(host=host, port=port, label="nesp-view", verbose=verbose)
        self.server.gui.configure_theme(
            control_width="large", show_share_button=False, show_logo=False
        )
        self.server.gui.main_panel.dock_right()
        self.server.gui.main_panel.set_width(panel_width)
        self.server.scene.set_up_direction("+z")
        self._add_frustums()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    @property
    def port(self) -> int:
        return self.server.get_port()

    def _add_frustums(self) -> None:
        scale = 0.1 * float(np.linalg.norm(self._centres() - self.centre, axis=-1).mean() or 1.0)
        import viser.transforms as vtf

        for label, view in self.labelled.items():
            rotation, position, fov_y = view_pose(view)
            frustum = self.server.scene.add_camera_frustum(
                f"/cameras/{label}",
                fov=fov_y,
                aspect=view.width / view.height,
                scale=scale,
                thickness=2.0,
                thickness_units="screen",
                color=(200, 60, 40) if view.stokes is not None else (90, 90, 90),
                wxyz=vtf.SO3.from_matrix(rotation).wxyz,
                position=position,
            )
            frustum.on_click(lambda event, v=view: self._snap(event.client, v))

    def _centres(self) -> np.ndarray:
        return np.stack([view_pose(v)[1] for v in self.views])

    # --- per client ---------------------------------------------------------------------

    def _connect(self, client) -> None:
        session = ViewerSession(client.client_id)
        settings = _Settings(seam=False, wavelength_nm=None)
        if self.wavelengths is not None:
            settings.wavelength_nm = 0.5 * sum(self.wavelengths)
        gui = client.gui
        names = " | ".join(r.name for r in self.runs)
        rows = [r.name for r in self.runs]
        if len(self.runs) == 2:
            rows.append(f"{self.runs[0].name} − {self.runs[1].name}")
        rows.append("ground truth of the nearest dataset view")
        gui.add_markdown(
            f"**nesp-view** — {names}\n\nColumns: s0 · DoP · AoLP · s1/s0 · s2/s0. "
            f"Rows: {'; '.join(rows)}."
        )
        image = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="panels", format="png")
        status = gui.add_markdown("waiting for the camera …")
        seam = gui.add_checkbox("Duff-plane seam overlay", initial_value=False)
        choice = gui.add_dropdown(
            "dataset view", list(self.labelled), initial_value=self._label(self._default())
        )
        snap = gui.add_button("snap to dataset view")
        slider = None
        if self.wavelengths is not None:
            low, high = self.wavelengths
            slider = gui.add_slider(
                "wavelength (nm)", min=low, max=high, step=1.0, initial_value=settings.wavelength_nm
            )

        def publish(frame: ViewerFrame, level: int, seconds: float) -> None:
            frame.level, frame.seconds = level, seconds
            h, w = frame.view.height, frame.view.width
            session.times[f"{w}x{h}"] = seconds
            with self._frame_event:
                session.frames += 1
                frame.number = session.frames
                session.latest = frame
                self._frame_event.notify_all()
            image.image = frame.image
            client.scene.set_background_image(
                viz.s0_image(frame.rendered[0]["stokes"]), format="png"
            )
            times = ", ".join(f"{k}: {v:.2f} s" for k, v in session.times.items())
            where = f"dataset view {frame.view.name}" if frame.dataset_view else "free camera"
            status.content = (
                f"frame {frame.number}, {w}×{h} px ({where}), level {level + 1}/{frame.levels} "
                f"in {seconds:.2f} s. Last times: {times}. "
                f"Ground truth: {frame.ground_truth}."
            )

        def failed(exc: BaseException) -> None:
            session.errors.append(f"{type(exc).__name__}: {exc}")
            status.content = f"render failed: {exc}"

        renderer = ProgressiveRenderer(self._render, publish, failed)
        with self._lock:
            self.sessions[client.client_id] = session
            self._renderers[client.client_id] = renderer
            self._settings[client.client_id] = settings

        def rerender(_=None) -> None:
            settings.seam = bool(seam.value)
            if slider is not None:
                settings.wavelength_nm = float(slider.value)
            self._request(client, settings)

        seam.on_update(rerender)
        if slider is not None:
            slider.on_update(rerender)
        snap.on_click(lambda _: self._snap(client, self.labelled[choice.value]))
        client.camera.on_update(lambda _: rerender())
        self._snap(client, self._default())

    def _disconnect(self, client) -> None:
        with self._lock:
            renderer = self._renderers.pop(client.client_id, None)
            self._settings.pop(client.client_id, None)
            self.sessions.pop(client.client_id, None)
        if renderer is not None:
            renderer.close()

    def _default(self) -> View:
        tests = [v for v in self.runs[0].dataset.splits.get("test", []) if v.stokes is not None]
        return (tests or self.scored or self.views)[0]

    def _label(self, view: View) -> str:
        return next(label for label, v in self.labelled.items() if v is view)

    def _snap(self, client, view: View) -> None:
        """Move the tab's camera to a dataset view (its frames are then that view itself)."""
        settings = self._settings.get(client.client_id)
        if settings is None:
            return
        rotation, position, fov_y = view_pose(view)
        distance = float(np.linalg.norm(self.centre - position)) or 1.0
        with client.atomic():
            client.camera.fov = fov_y
            client.camera.up_direction = -rotation[:, 1]
            client.camera.position = position
            client.camera.look_at = position + distance * rotation[:, 2]
        self._request(client, settings)

    def dataset_view_at(self, rotation: np.ndarray, position: np.ndarray, fov_y: float):
        """The dataset view whose camera is this one (rotation ``(3, 3)`` OpenCV axes,
        position, vertical field of view; to 1e-3, the browser's float32 round trip), or
        None."""
        for view in self.views:
            r_view, p_view, fov_view = view_pose(view)
            scale = float(np.linalg.norm(p_view - self.centre)) or 1.0
            if (
                np.linalg.norm(position - p_view) <= 1e-3 * scale
                and np.allclose(rotation, r_view, atol=1e-3)
                and abs(fov_y - fov_view) <= 1e-3
            ):
                return view
        return None

    def _request(self, client, settings: _Settings) -> None:
        """Render the tab's current camera: the dataset view it is at, else the levels."""
        import viser.transforms as vtf

        camera = client.camera
        rotation = vtf.SO3(np.asarray(camera.wxyz)).as_matrix()
        position = np.asarray(camera.position, dtype=np.float64)
        view = self.dataset_view_at(rotation, position, float(camera.fov))
        if view is not None:
            levels = [view]
        else:
            aspect = float(camera.aspect)
            levels = [
                camera_view(
                    rotation, position, float(camera.fov), *level_size(n, aspect), VIEWER_CAMERA
                )
                for n in self.levels
            ]
        renderer = self._renderers.get(client.client_id)
        if renderer is not None:
            renderer.request(RenderJob(levels, _Settings(settings.seam, settings.wavelength_nm)))

    def _render(self, job: RenderJob, view: View) -> ViewerFrame:
        settings: _Settings = job.settings
        rendered = render_runs(self.runs, view, self.chunk, self.device, settings.wavelength_nm)
        gt = None
        if self.scored:
            rotation, position, _ = view_pose(view)
            gt = self.scored[nearest_view(self.scored, rotation, position)]
        image = frame_image(rendered, gt, settings.seam, self.panel_height)
        return ViewerFrame(
            image, rendered, view, None if gt is None else gt.name, levels=len(job.levels)
        )

    # --- for scripts and tests ----------------------------------------------------------

    def wait_for_frame(self, after: int = 0, timeout: float = 30.0) -> ViewerFrame | None:
        """The first frame numbered above ``after`` shown to any tab, or None after
        ``timeout`` seconds."""
        end = time.monotonic() + timeout
        with self._frame_event:
            while True:
                best = [
                    s.latest
                    for s in self.sessions.values()
                    if s.latest is not None and s.latest.number > after
                ]
                if best:
                    return best[0]
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._frame_event.wait(left)

    def stop(self) -> None:
        """Stop the render threads and the server."""
        with self._lock:
            renderers = list(self._renderers.values())
            self._renderers.clear()
        for renderer in renderers:
            renderer.close()
        self.server.stop()
