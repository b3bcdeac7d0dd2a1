"""A spectral run renders at the slider's wavelength (default: the middle of its range)."""

from __future__ import annotations

import torch

from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.eval.views import render_view
from nesp_s2l2.train.experiment import model_of
from nesp_s2l2.viewer.panels import ViewerRun, frame_image, render_runs

from .conftest import TINY


def test_spectral_run_renders_at_the_chosen_wavelength():
    from nesp_s2l2.train.config import config_from_dict

    torch.manual_seed(0)
    config = config_from_dict({**TINY, "model": {**TINY["model"], "spectral": True}}, "spectral")
    scene = analytic_scene(size=8, train_azimuths=2, test_azimuths=(22.0,))
    model = model_of(config, scene.scene_bbox, 1, [500.0, 550.0, 600.0]).eval()
    run = ViewerRun("spectral", model, scene)
    assert run.wavelength_range() == (500.0, 600.0)
    view = scene.splits["test"][0]
    at_520 = render_runs([run], view, wavelength_nm=520.0)[0]["stokes"]
    direct = render_view(model, view, wavelengths_nm=[520.0])["stokes"]
    torch.testing.assert_close(at_520, direct, atol=0, rtol=0)
    assert at_520.shape == (8, 8, 1, 4)
    assert not torch.allclose(at_520, render_runs([run], view, wavelength_nm=590.0)[0]["stokes"])
    middle = render_view(model, view, wavelengths_nm=[550.0])["stokes"]
    torch.testing.assert_close(render_runs([run], view)[0]["stokes"], middle, atol=0, rtol=0)
    # a one-band run beside the colour ground truth still lays out
    assert frame_image(render_runs([run], view), view, panel_height=16).shape[0] == 16 * 2 + 2
