"""Helpers for the Mitsuba tests: small configs built in code."""

from __future__ import annotations

import copy
from typing import Any

import pytest

pytest.importorskip("mitsuba")

SCALAR = "scalar_spectral_polarized"

BASE: dict[str, Any] = {
    "name": "unit",
    "render": {"width": 8, "height": 6, "spp": 2, "max_depth": 3, "variant": SCALAR},
    "cameras": {
        "target": [0, 0, 1],
        "radius": 4.0,
        "groups": [{"split": "train", "placement": "orbit", "count": 2, "elevation_deg": 0}],
    },
    "materials": {"metal": {"type": "conductor", "material": "Al"}},
    "emitters": [{"type": "constant", "radiance": 1.0}],
    "objects": [{"shape": "sphere", "center": [0, 0, 1], "radius": 0.5, "material": "metal"}],
}


def make_config(**sections: Any) -> dict[str, Any]:
    """A deep copy of BASE with top-level sections replaced."""
    cfg = copy.deepcopy(BASE)
    cfg.update(copy.deepcopy(sections))
    return cfg


@pytest.fixture(name="make_config")
def make_config_fixture():
    """The :func:`make_config` builder (tests take it as a fixture: no package imports)."""
    return make_config
