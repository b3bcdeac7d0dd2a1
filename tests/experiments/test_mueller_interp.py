"""The pBRDF-table interpolation study (nesp_s2l2.experiments.mueller_interp), tiny size.

Physical claims: near the θφ pole the frame-free error is ≥ 10× below the θφ-frame error,
frame-free errors do not depend on the world rotation about the normal-tilt's world z,
and the outputs are written atomically as JSON + markdown + figure.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest
import torch

from nesp_s2l2.experiments.mueller_interp import (
    StudySpec,
    binned_table,
    incident_direction,
    run_setup,
    singular_distances,
    write_study,
)
from nesp_s2l2.mueller_table import analytic_pbrdf

TINY = StudySpec(grid1=(7, 24), map1=(9, 36), near1=400, grid2=(4, 8), queries2=300, near2=200)


def test_frame_free_beats_theta_phi_frames_near_the_pole_and_is_field_independent():
    # Catches: a frame-free path that interpolated the stored entries (ratio ~1), distances
    # measured in local instead of world coordinates (no queries in the 0-5° bins).
    res = run_setup(analytic_pbrdf, TINY, "i")
    tab = binned_table(res)
    ratio = tab["ratio_within_5deg"]["theta_phi"]["theta_phi/frame_free (all)"]
    assert ratio["n"] > 60
    assert ratio["median_ratio"] >= 10.0, ratio
    assert res.invariance < 1e-12


@pytest.mark.slow
def test_frame_free_errors_do_not_depend_on_a_world_rotation_about_z():
    # Rotating the world about its z axis moves neither singular set; the frame-free error
    # of the same physical queries must be the same to rounding (the θφ-frame one too, as
    # the θφ field is symmetric about z; the Duff field is not, so its error changes).
    a = run_setup(analytic_pbrdf, TINY, "ii")
    b = run_setup(analytic_pbrdf, replace(TINY, world_yaw_deg=70.0), "ii")
    assert torch.allclose(a.dist_duff, b.dist_duff, atol=1e-9)
    for method in ("frame_free", "frame_free_renorm", "theta_phi"):
        diff = float((a.errors[method] - b.errors[method]).abs().max())
        assert diff < 1e-12, (method, diff)
    assert float((a.errors["duff"] - b.errors["duff"]).abs().max()) > 1e-6


@pytest.mark.slow
def test_study_writes_json_markdown_and_figure(tmp_path):
    res = {"i": run_setup(analytic_pbrdf, TINY, "i"), "ii": run_setup(analytic_pbrdf, TINY, "ii")}
    paths = write_study(res, TINY, tmp_path, "tiny")
    data = json.loads(paths["json"].read_text())
    assert set(data["setups"]) == {"i", "ii"}
    assert "0-1°" in paths["markdown"].read_text()
    assert paths["figure"].stat().st_size > 10_000


@pytest.mark.parametrize("mode", ["pole", "plane"])
def test_the_incident_direction_puts_the_specular_lobe_on_the_singular_set(mode):
    spec = StudySpec(wi_mode=mode)
    wi = incident_direction(spec)
    mirror = torch.stack((-wi[0], -wi[1], wi[2]))
    assert float(wi[2]) > 0.3 and abs(float(wi.norm()) - 1) < 1e-12
    dist_tp, dist_duff = singular_distances(mirror[None], spec.to_world)
    assert float((dist_tp if mode == "pole" else dist_duff)[0]) < 1e-5
    if mode == "plane":
        world = spec.to_world @ mirror
        azimuth = math.degrees(math.atan2(float(world[1]), float(world[0]))) % 90.0
        assert abs(azimuth - 45.0) < 1e-9


def test_the_duff_seam_flips_linear_polarization_at_45_degrees_and_vanishes_at_0():
    """The claim behind wi_mode="plane": across the world xy-plane at azimuth a the Duff
    frames turn Stokes vectors by 4a (an independent check with rotate_stokes)."""
    from nesp_s2l2.frames import duff_frame, rotate_stokes

    s = torch.tensor([1.0, 0.6, 0.3, 0.1], dtype=torch.float64)
    for a_deg, expected in ((45.0, torch.tensor([1.0, -0.6, -0.3, 0.1])), (0.0, s), (90.0, s)):
        a = math.radians(a_deg)
        eps = 1e-9
        above = torch.tensor([math.cos(a), math.sin(a), eps], dtype=torch.float64)
        below = torch.tensor([math.cos(a), math.sin(a), -eps], dtype=torch.float64)
        # The same light (z within 1e-9) written in the frame just above, then just below.
        out = rotate_stokes(s, duff_frame(above), duff_frame(below), validate=False)
        torch.testing.assert_close(out, expected.double(), atol=1e-7, rtol=0)
