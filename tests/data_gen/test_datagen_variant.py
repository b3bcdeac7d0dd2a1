"""Variant selection: LLVM only after a subprocess proved it works; scalar fallback."""

from __future__ import annotations

import os

import pytest

from data_gen import variant

pytestmark = pytest.mark.mitsuba


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("NESP_DATAGEN_CACHE", str(tmp_path / "cache"))


def test_explicit_scalar_needs_no_probe(monkeypatch):
    monkeypatch.setattr(variant, "probe_llvm", lambda *a, **k: pytest.fail("probed"))
    assert variant.choose_variant("scalar_spectral_polarized") == (
        "scalar_spectral_polarized",
        None,
    )


def test_auto_falls_back_to_scalar(monkeypatch):
    monkeypatch.setattr(variant, "llvm_candidates", lambda: ["/nonexistent/libLLVM-19.so"])
    assert variant.choose_variant("auto") == ("scalar_spectral_polarized", None)
    with pytest.raises(RuntimeError, match="libLLVM"):
        variant.choose_variant("llvm_ad_spectral_polarized")


def test_env_path_is_tried_first(monkeypatch, tmp_path):
    fake = tmp_path / "libLLVM-99.so"
    fake.write_bytes(b"not a library")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(fake))
    assert variant.llvm_candidates()[0] == str(fake)
    assert variant.probe_llvm(str(fake)) is False  # fails in the subprocess, not here
    # cached verdict
    assert (tmp_path / "cache" / "llvm_probe.json").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("major", [14, 15])
def test_old_system_llvm_is_rejected_without_crashing(major):
    path = f"/usr/lib/x86_64-linux-gnu/libLLVM-{major}.so"
    if not os.path.isfile(path):
        pytest.skip(f"{path} not installed")
    assert path not in variant.llvm_candidates()
    assert variant.probe_llvm(path) is False


def test_working_llvm_is_found_when_installed():
    good = [p for p in variant.llvm_candidates() if variant.probe_llvm(p)]
    if not good:
        pytest.skip("no working libLLVM >= 17 on this machine")
    name, path = variant.choose_variant("auto")
    assert name == "llvm_ad_spectral_polarized" and path == good[0]
    assert os.environ["DRJIT_LIBLLVM_PATH"] == path
