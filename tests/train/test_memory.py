"""keep_freed_memory: glibc's mmap / trim thresholds raised once per process."""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

import pytest

from nesp_s2l2.train import memory


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc only")
def test_keep_freed_memory_takes_effect_once_on_glibc():
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        assert libc.gnu_get_libc_version is not None
    except (OSError, AttributeError):
        pytest.skip("not glibc")
    assert memory.keep_freed_memory() is True
    calls = []
    real = memory.ctypes.CDLL
    memory.ctypes.CDLL = lambda *a, **k: calls.append(a) or real(*a, **k)
    try:
        assert memory.keep_freed_memory() is True  # cached: libc is not asked again
    finally:
        memory.ctypes.CDLL = real
    assert calls == []
