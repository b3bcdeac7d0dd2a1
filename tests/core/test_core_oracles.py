"""The oracle packages of the coefficient-convention tests cannot silently disappear: a
missing one skips locally but fails under CI."""

from __future__ import annotations

import pytest

from tests.core.core_helpers import import_oracle


def test_a_missing_oracle_is_an_error_under_ci(monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(ImportError, match="under CI it is required"):
        import_oracle("nesp_s2l2_no_such_oracle")


def test_a_missing_oracle_skips_locally(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="not installed"):
        import_oracle("nesp_s2l2_no_such_oracle")


def test_installed_oracles_import():
    assert import_oracle("math").sqrt(4.0) == 2.0
