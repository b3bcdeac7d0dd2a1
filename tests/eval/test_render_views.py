"""Rendering held-out views in chunks (:mod:`nesp_s2l2.eval.views`): any chunk size gives the
same images, rays are made per chunk, the progress bar counts the rays, and the metrics hold
the seconds per view."""

from __future__ import annotations

import pytest
import torch

from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.synthetic import analytic_scene
from nesp_s2l2.eval.export import png_upscale
from nesp_s2l2.eval.views import evaluate_views, render_view
from nesp_s2l2.train.config import config_from_dict
from nesp_s2l2.train.experiment import model_of
from tests.eval.eval_helpers import SMALL


@pytest.fixture(scope="module")
def scene_and_model():
    scene = analytic_scene(size=12, train_azimuths=2, test_azimuths=(22.0, 113.0))
    torch.manual_seed(0)
    model = model_of(config_from_dict(SMALL, "render test"), scene.scene_bbox, 3).eval()
    return scene, model


def test_any_chunk_renders_the_same_view(scene_and_model):
    """Chunks of 50, 100 and all 144 rays: the same images (to float32 matmul rounding), the
    rays of the view itself, and the model's training mode restored."""
    scene, model = scene_and_model
    view = scene.splits["test"][0]
    whole = render_view(model, view, chunk=10**6)
    rays = view_rays(view)
    assert torch.equal(whole["directions"], rays.directions.reshape(12, 12, 3))
    assert torch.equal(whole["frames"], rays.camera_frames.reshape(12, 12, 3, 3))
    assert whole["stokes"].shape == (12, 12, 3, 4) and whole["opacity"].shape == (12, 12)
    model.train()
    for chunk in (50, 100):
        part = render_view(model, view, chunk=chunk)
        for key, value in whole.items():
            torch.testing.assert_close(part[key], value, atol=1e-6, rtol=1e-5)
    assert model.training
    model.eval()
    with pytest.raises(ValueError, match="chunk: rays rendered at once must be >= 1, got 0"):
        render_view(model, view, chunk=0)


def test_scoring_reports_the_seconds_per_view_and_shows_progress(scene_and_model, capsys):
    scene, model = scene_and_model
    views = scene.splits["test"]
    m = evaluate_views(model, views, chunk=50, progress=True)
    assert len(m["view_seconds"]) == 2 and all(s > 0 for s in m["view_seconds"])
    assert m["seconds_per_view"] == pytest.approx(sum(m["view_seconds"]) / 2)
    err = capsys.readouterr().err
    assert "render 2 view(s)" in err and "288/288" in err  # 2 views × 144 rays
    quiet = evaluate_views(model, views, chunk=50, progress=False)
    assert capsys.readouterr().err == ""
    assert quiet["s0_psnr"] == pytest.approx(m["s0_psnr"], abs=1e-9)


def test_pngs_are_magnified_only_while_small():
    assert [png_upscale(s, s) for s in (24, 64, 100, 128, 256, 612)] == [4, 4, 2, 2, 1, 1]
    assert png_upscale(612, 512) == 1
