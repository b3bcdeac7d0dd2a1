"""Every installed console script of the package resolves and explains itself."""

from __future__ import annotations

import importlib
from importlib import metadata

import pytest

SCRIPTS = {
    ep.name: ep.value
    for ep in metadata.distribution("nesp_s2l2").entry_points
    if ep.group == "console_scripts"
}


def _main(target: str):
    module, func = target.split(":")
    return getattr(importlib.import_module(module), func)


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_help_exits_cleanly(name, capsys):
    with pytest.raises(SystemExit) as exc:
        _main(SCRIPTS[name])(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage:") and len(out) > 200


def test_expected_commands_are_registered():
    expected = {
        "nesp-s2l2",
        "nesp-datagen",
        "nesp-train",
        "nesp-render",
        "nesp-envmap",
        "nesp-capture",
    }
    assert expected <= set(SCRIPTS)


def test_rf_demo_is_passed_through(capsys):
    with pytest.raises(SystemExit) as exc:
        _main(SCRIPTS["nesp-s2l2"])(["rf-demo", "--help"])
    assert exc.value.code == 0
    assert "--heads" in capsys.readouterr().out
