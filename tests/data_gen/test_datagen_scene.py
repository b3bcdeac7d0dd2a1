"""Every shape kind loads; the content box and the world pose are applied to all of them."""

from __future__ import annotations

import numpy as np
import pytest

from data_gen.cameras import euler_xyz_matrix
from data_gen.config import parse_config
from data_gen.render import ViewRenderer
from nesp_s2l2.data.poses import look_at

pytestmark = pytest.mark.mitsuba

OBJ = """v 0 0 0
v 1 0 0
v 0 1 0
v 0 0 1
f 1 3 2
f 1 2 4
f 1 4 3
f 2 3 4
"""


TOP_VIEW = look_at([0.5, 0.3, 8.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0])


def _config(tmp_path, make_config, pose=(0.0, 0.0, 0.0)):
    (tmp_path / "tet.obj").write_text(OBJ)
    return parse_config(
        make_config(
            materials={
                "m": {"type": "diffuse", "reflectance": 0.5},
                "glass": {"type": "roughdielectric", "alpha": 0.1, "int_ior": "bk7"},
            },
            objects=[
                {
                    "name": "ball",
                    "shape": "sphere",
                    "center": [1, 0, 1],
                    "radius": 0.5,
                    "material": "m",
                },
                {
                    "name": "crate",
                    "shape": "box",
                    "center": [-1, 0, 0.5],
                    "size": [1, 0.5, 0.2],
                    "material": "glass",
                },
                {
                    "name": "ring",
                    "shape": "torus",
                    "center": [0, 2, 0],
                    "major_radius": 0.5,
                    "minor_radius": 0.1,
                    "material": "m",
                },
                {
                    "name": "tube",
                    "shape": "cylinder",
                    "center": [0, -2, 1],
                    "radius": 0.2,
                    "length": 2.0,
                    "material": "m",
                },
                {"name": "cap", "shape": "disk", "center": [0, -2, 2], "radius": 0.2},
                {
                    "name": "tet",
                    "shape": "mesh",
                    "filename": "tet.obj",
                    "center": [2, 2, 0],
                    "scale": 0.5,
                    "material": "m",
                },
                {
                    "name": "sheet",
                    "shape": "rectangle",
                    "center": [0, 0, 0],
                    "size": [6, 6],
                    "material": "m",
                },
                {
                    "name": "light",
                    "shape": "rectangle",
                    "center": [0, 0, 5],
                    "size": [1, 1],
                    "euler_xyz_deg": [180, 0, 0],
                    "emitter": {"radiance": 5.0},
                    "background": True,
                },
            ],
            world_pose={"euler_xyz_deg": list(pose)},
        ),
        str(tmp_path / "shapes.yaml"),
        tmp_path,
    )


def _boxes(renderer):
    return {
        s.id(): (np.array(s.bbox().min), np.array(s.bbox().max)) for s in renderer.scene.shapes()
    }


def test_shapes_and_content_box(tmp_path, make_config):
    cfg = _config(tmp_path, make_config)
    renderer = ViewRenderer(
        cfg,
        4,
        4,
        1,
        "scalar_spectral_polarized",
        np.eye(3),
        TOP_VIEW,
    )
    boxes = _boxes(renderer)
    np.testing.assert_allclose(boxes["ball"][0], [0.5, -0.5, 0.5], atol=1e-5)
    np.testing.assert_allclose(boxes["crate"][1], [-0.5, 0.25, 0.6], atol=1e-5)
    np.testing.assert_allclose(boxes["ring"][1], [0.6, 2.6, 0.1], atol=1e-2)
    np.testing.assert_allclose(boxes["tube"][0][2], 0.0, atol=1e-5)
    np.testing.assert_allclose(boxes["tube"][1][2], 2.0, atol=1e-5)
    np.testing.assert_allclose(boxes["tet"][1], [2.5, 2.5, 0.5], atol=1e-5)
    lo, hi = renderer.scene_bbox
    assert hi[2] < 4.0  # the background light is left out
    assert lo[0] < -2.9 and hi[0] > 2.9  # the floor sheet is in
    image = renderer.render(TOP_VIEW, seed=0)
    assert image.shape == (4, 4, 3, 4) and np.isfinite(image).all()


def test_world_pose_moves_every_shape(tmp_path, make_config):
    pose = (10.0, 20.0, 30.0)
    rot = euler_xyz_matrix(pose)
    cfg = _config(tmp_path, make_config, pose)
    renderer = ViewRenderer(cfg, 4, 4, 1, "scalar_spectral_polarized", rot, TOP_VIEW)
    boxes = _boxes(renderer)
    centre = 0.5 * (boxes["ball"][0] + boxes["ball"][1])
    np.testing.assert_allclose(centre, rot @ [1, 0, 1], atol=1e-5)
    tet_lo = boxes["tet"][0]
    np.testing.assert_allclose(
        tet_lo,
        np.min(
            (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]) * 0.5 + [2, 2, 0]) @ rot.T,
            axis=0,
        ),
        atol=1e-5,
    )
    ring_centre = 0.5 * (boxes["ring"][0] + boxes["ring"][1])
    np.testing.assert_allclose(ring_centre, rot @ [0, 2, 0], atol=2e-2)


# One valid value per material parameter (by name; every other parameter is a colour).
_VALUES = {
    "material": "Au",
    "distribution": "ggx",
    "int_ior": 1.5,
    "ext_ior": 1.0,
    "alpha": 0.2,
    "theta_deg": 0.2,
    "transmittance": 0.2,
    "nonlinear": True,
    "polarizing": True,
}


def test_every_material_parameter_is_a_mitsuba_parameter(tmp_path, make_config):
    """The config schema and Mitsuba's plugins agree: every material with ALL its parameters
    loads (Mitsuba rejects unknown plugin parameters)."""
    import mitsuba as mi

    from data_gen.config_specs import MATERIAL_TYPES
    from data_gen.scene import _bsdf
    from data_gen.variant import set_variant

    set_variant("scalar_spectral_polarized")
    for schema in MATERIAL_TYPES:
        mtype = schema.model_fields["type"].annotation.__args__[0]
        params = {}
        for key in schema.model_fields:
            if key == "type" or key in ("eta", "k") and "material" in schema.model_fields:
                continue  # material names and eta/k are alternatives
            params[key] = _VALUES.get(key, [0.5, 0.4, 0.3])
        if mtype == "polarizer":
            params["transmittance"] = 0.9
        cfg = parse_config(make_config(materials={"metal": {"type": mtype, **params}}), "m.yaml")
        bsdf = mi.load_dict(_bsdf(cfg.materials["metal"]))
        assert bsdf is not None, mtype
    eta_k = parse_config(
        make_config(materials={"metal": {"type": "conductor", "eta": 0.2, "k": [3.0, 2.5, 2.0]}}),
        "m.yaml",
    )
    assert mi.load_dict(_bsdf(eta_k.materials["metal"])) is not None


def test_envmap_and_directional_emitters(tmp_path, make_config):
    """An environment map's top rows are the world's sky (+z), scaled by ``scale``, and
    unpolarized; a directional light adds nothing to rays that see the sky directly."""
    from nesp_s2l2.io.exr import write_exr_channels

    sky = np.ones((8, 16), np.float32)
    sky[4:] = 0.1  # the lower half of the sphere is dim
    write_exr_channels(tmp_path / "sky.exr", {"R": sky, "G": sky, "B": sky})
    cfg = parse_config(
        make_config(
            emitters=[
                {
                    "type": "envmap",
                    "filename": "sky.exr",
                    "scale": 2.0,
                    "euler_xyz_deg": [0, 0, 45],  # about z: keeps the rows' heights
                },
                {"type": "directional", "direction": [0, 0, -1], "irradiance": 1.0},
            ]
        ),
        str(tmp_path / "env.yaml"),
        tmp_path,
    )
    # Cameras far from the scene's sphere, looking straight up and straight down (a 40° view
    # stays inside one half of the map).
    up_view = look_at([6.0, 6.0, 1.0], [6.0, 6.0, 9.0], [0.0, 1.0, 0.0])
    down_view = look_at([6.0, 6.0, 1.0], [6.0, 6.0, -9.0], [0.0, 1.0, 0.0])
    renderer = ViewRenderer(cfg, 4, 4, 16, "scalar_spectral_polarized", np.eye(3), up_view)
    for view, level in ((up_view, 1.0), (down_view, 0.1)):
        image = renderer.render(view, seed=1)
        assert image.shape == (4, 4, 3, 4) and np.isfinite(image).all()
        # Spectral rendering samples wavelengths: per pixel and channel the grey sky comes
        # back with colour noise, its image mean within a few percent.
        np.testing.assert_allclose(image[..., 0].mean((0, 1)), 2 * level, rtol=0.06)
        np.testing.assert_allclose(image[..., 0].mean(-1), 2 * level, rtol=0.2)
        np.testing.assert_allclose(image[..., 1:], 0.0, atol=1e-6)  # unpolarized sky
    with pytest.raises(ValueError, match=r"emitters\[0\]\.filename: file not found"):
        parse_config(
            make_config(emitters=[{"type": "envmap", "filename": "none.exr"}]), "env.yaml", tmp_path
        )
