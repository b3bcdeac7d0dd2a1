"""Metrics inside a real capture's object mask (:class:`nesp_s2l2.eval.metrics.ObjectAccumulator`
through :class:`nesp_s2l2.eval.views.ViewScorer` and :func:`~nesp_s2l2.eval.views.evaluate_views`):
each checked against a number known by construction (a prediction equal to the target inside
the mask, an AoLP turned by a known angle, a hand count of the pixels above DoLP 0.1), not
against a second copy of the formula."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.data.types import View
from nesp_s2l2.eval.metrics import psnr
from nesp_s2l2.eval.report import DEMO_METRICS, METRICS, OBJECT_METRICS, metrics_table
from nesp_s2l2.eval.views import ViewScorer, evaluate_views, render_view

H, W = 10, 12
KEYS = (
    "s0_psnr_object",
    "s1_rmse_object",
    "s2_rmse_object",
    "aolp_error_object_deg",
    "aolp_pixels_object",
)
REFERENCE_KEYS = ("aolp_error_reference_deg", "aolp_pixels_reference")


def _target(seed: int = 0, channels: int = 3) -> tuple[torch.Tensor, torch.Tensor]:
    """(Stokes (H, W, C, 4) float32, its AoLP (H, W) in (−π/2, π/2]): one AoLP per pixel
    shared by the colours, DoLP in [0.2, 0.8], s0 per colour, s3 = 0."""
    g = torch.Generator().manual_seed(seed)
    alpha = (torch.rand(H, W, generator=g, dtype=torch.float64) - 0.5) * math.pi
    dolp = 0.2 + 0.6 * torch.rand(H, W, generator=g, dtype=torch.float64)
    s0 = 0.2 + torch.rand(H, W, channels, generator=g, dtype=torch.float64)
    lin = s0 * dolp[..., None]
    stokes = torch.stack(
        [
            s0,
            lin * torch.cos(2 * alpha)[..., None],
            lin * torch.sin(2 * alpha)[..., None],
            torch.zeros_like(s0),
        ],
        dim=-1,
    )
    return stokes.float(), alpha


def _rotated(stokes: torch.Tensor, degrees: float) -> torch.Tensor:
    """The same light with its AoLP turned by ``degrees``: s1 + i s2 → e^{2iδ} (s1 + i s2)."""
    c, s = math.cos(math.radians(2 * degrees)), math.sin(math.radians(2 * degrees))
    out = stokes.clone()
    out[..., 1] = c * stokes[..., 1] - s * stokes[..., 2]
    out[..., 2] = s * stokes[..., 1] + c * stokes[..., 2]
    return out


def _object() -> torch.Tensor:
    obj = torch.zeros(H, W, dtype=torch.bool)
    obj[2:8, 3:10] = True  # 42 pixels
    return obj


def _view(stokes, obj=None, mask=None, reference=None, name="v") -> View:
    return View(name, torch.eye(4), W, H, math.radians(40), stokes, None, mask, obj, reference)


def _score(pairs) -> dict:
    """ViewScorer over (view, prediction) pairs."""
    scorer = ViewScorer()
    for view, pred in pairs:
        d = view_rays(view).directions.reshape(view.height, view.width, 3)
        scorer.add(view, pred, d)
    return scorer.result()


def test_a_prediction_right_inside_the_mask_scores_perfectly_there():
    """Inside the mask pred = target; outside it is far off: the object metrics are inf PSNR
    and zero errors, the whole-image ones are not."""
    target, _ = _target()
    obj = _object()
    pred = target.clone()
    pred[~obj] += 0.5 * torch.randn(pred[~obj].shape, generator=torch.Generator().manual_seed(1))
    m = _score([(_view(target, obj), pred)])
    assert m["s0_psnr_object"] == math.inf
    assert m["s1_rmse_object"] == 0.0 and m["s2_rmse_object"] == 0.0
    assert m["aolp_error_object_deg"] == 0.0
    assert m["aolp_pixels_object"] == 42  # every object pixel has DoLP ≥ 0.2
    assert m["s0_psnr"] < 15 and m["s1_rmse"] > 0.1
    assert not any(k in m for k in REFERENCE_KEYS)  # no reference map


def test_constant_errors_inside_the_mask_give_closed_form_numbers():
    """s0 + 0.1 and s1 + 0.2 on every object pixel and colour (far more outside): the object
    PSNR is that of MSE 0.01 (20 dB), the s1 RMSE 0.2, the s2 RMSE 0."""
    target, _ = _target()
    obj = _object()
    pred = target.clone()
    pred[..., 0] += torch.where(obj, 0.1, 0.7)[..., None]
    pred[..., 1] += torch.where(obj, 0.2, -0.9)[..., None]
    m = _score([(_view(target, obj), pred)])
    assert m["s0_psnr_object"] == pytest.approx(20.0, abs=1e-5)
    assert m["s1_rmse_object"] == pytest.approx(0.2, abs=1e-6)
    assert m["s2_rmse_object"] == 0.0
    assert m["s0_psnr"] < 10


@pytest.mark.parametrize(("turn", "error"), [(10.0, 10.0), (170.0, 10.0), (-10.0, 10.0)])
def test_an_aolp_turned_by_a_known_angle_is_that_far_modulo_180(turn, error):
    """AoLP turned by 10°, 170° (= −10° modulo 180°) or −10° everywhere: 10° off; 90°: the
    largest possible error."""
    target, _ = _target()
    obj = _object()
    m = _score([(_view(target, obj), _rotated(target, turn))])
    assert m["aolp_error_object_deg"] == pytest.approx(error, abs=1e-3)
    ortho = _score([(_view(target, obj), _rotated(target, 90.0))])
    assert ortho["aolp_error_object_deg"] == pytest.approx(90.0, abs=1e-3)


def test_only_pixels_above_dolp_01_of_the_colour_sum_count():
    """Object pixels made unpolarized (DoLP 0.05), or whose colours are polarized
    crosswise (R at AoLP 0°, G at 90°, DoLP 0.3 each, B unpolarized: their sum has DoLP 0),
    or whose s1 is unobserved in one colour, are left out; the others counted by hand. The
    pixels left out carry a wrong prediction that would raise the error if counted."""
    target, _ = _target()
    obj = _object()
    low = [(2, 3), (2, 4), (5, 5)]
    cross = [(3, 3), (7, 9)]
    unseen = (4, 6)
    mask = torch.ones(target.shape, dtype=torch.bool)
    mask[..., 3] = False
    for r, c in low:
        target[r, c, :, 1:3] = target[r, c, :, 0:1] * 0.05 / math.sqrt(2)  # DoLP 0.05
    for r, c in cross:
        target[r, c, :, 0] = 1.0
        target[r, c, :, 2] = 0.0
        target[r, c, :, 1] = torch.tensor([0.3, -0.3, 0.0])
    mask[unseen[0], unseen[1], 1, 1] = False
    target[unseen[0], unseen[1], 1, 1] = float("nan")  # unobserved: any value
    pred = target.clone()
    pred[unseen[0], unseen[1], 1, 1] = 0.0
    for r, c in [*low, *cross, unseen]:
        pred[r, c] = _rotated(target[r, c].nan_to_num(), 45.0)
    m = _score([(_view(target, obj, mask), pred)])
    assert m["aolp_pixels_object"] == 42 - len(low) - len(cross) - 1
    assert m["aolp_error_object_deg"] == pytest.approx(0.0, abs=1e-4)
    assert math.isfinite(m["s1_rmse_object"])
    # the same cross-polarized pixels read per colour would each have DoLP 0.3: the sum counts
    assert torch.hypot(target[3, 3, 0, 1], target[3, 3, 0, 2]) / target[3, 3, 0, 0] > 0.1


def test_the_reference_map_is_scored_on_the_same_pixels():
    """A reference map 10° from the measured AoLP (wrapped into [0, π), the measured in
    (−π/2, π/2]): a perfect prediction is 0° from the measurement and 10° from the map; a view
    without a map adds to the object error, not to the reference one."""
    target, alpha = _target()
    obj = _object()
    reference = torch.remainder(alpha + math.radians(10.0), math.pi).float()
    m = _score(
        [
            (_view(target, obj, reference=reference, name="a"), target.clone()),
            (_view(target, obj, name="b"), _rotated(target, 30.0)),
        ]
    )
    assert m["aolp_error_reference_deg"] == pytest.approx(10.0, abs=1e-3)
    assert m["aolp_pixels_reference"] == 42 and m["aolp_pixels_object"] == 84
    assert m["aolp_error_object_deg"] == pytest.approx(15.0, abs=1e-3)  # (0 + 30) / 2
    mirrored = torch.remainder(-alpha, math.pi).float()
    far = _score([(_view(target, obj, reference=mirrored), target.clone())])
    assert far["aolp_error_reference_deg"] > 20.0


def test_keys_are_absent_without_masks_and_pool_only_masked_views():
    target, _ = _target()
    m = _score([(_view(target), target + 0.1)])
    assert not any(k in m for k in KEYS + REFERENCE_KEYS)
    both = _score([(_view(target), target + 0.3), (_view(target, _object()), target.clone())])
    assert both["s0_psnr_object"] == math.inf and both["aolp_pixels_object"] == 42


def test_object_metrics_are_registered_but_not_in_the_seam_table():
    assert set(OBJECT_METRICS) == set(KEYS + REFERENCE_KEYS) <= set(METRICS)
    assert not set(OBJECT_METRICS) & set(DEMO_METRICS)
    table = metrics_table({"run": {"s0_psnr_object": 31.234, "aolp_pixels_object": 7}}, KEYS)
    assert "31.23" in table and "7" in table


def test_reference_aolp_must_match_the_view():
    target, _ = _target()
    with pytest.raises(ValueError, match="reference_aolp must be a float32 tensor"):
        _view(target, reference=torch.zeros(H, W - 1))
    with pytest.raises(ValueError, match="reference_aolp must be a float32 tensor"):
        _view(target, reference=torch.zeros(H, W, dtype=torch.float64))


def test_evaluate_views_scores_a_rendered_view_inside_its_mask():
    """A tiny model on the analytic scene's test views with an object mask on one: the object
    PSNR is that of the rendered image's squared error over the mask's pixels."""
    from nesp_s2l2.data.synthetic import analytic_scene
    from nesp_s2l2.train.config import config_from_dict
    from nesp_s2l2.train.experiment import model_of
    from tests.eval.eval_helpers import SMALL

    scene = analytic_scene(size=12, train_azimuths=2, test_azimuths=(22.0, 113.0))
    torch.manual_seed(0)
    model = model_of(config_from_dict(SMALL, "object test"), scene.scene_bbox, 3).eval()
    views = list(scene.splits["test"])
    plain = evaluate_views(model, views, chunk=100, progress=False)
    assert not any(k in plain for k in KEYS)
    obj = torch.zeros(12, 12, dtype=torch.bool)
    obj[3:9, 2:7] = True
    views[1] = dataclasses.replace(views[1], object_mask=obj)
    m = evaluate_views(model, views, chunk=100, progress=False)
    rendered = render_view(model, views[1], chunk=100)["stokes"].double()
    err = (rendered - views[1].stokes.double())[obj][..., 0]
    assert m["s0_psnr_object"] == pytest.approx(psnr(float((err**2).mean())), abs=1e-6)
    assert m["s0_psnr"] == pytest.approx(plain["s0_psnr"], abs=1e-9)
    assert 0 <= m["aolp_pixels_object"] <= 30
