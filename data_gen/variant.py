"""Choosing the Mitsuba variant: LLVM (JIT, several times faster) when it works, else scalar.

``llvm_ad_spectral_polarized`` needs a libLLVM >= 17 that Dr.Jit can load; older system
LLVMs (14, 15) crash the process. :func:`choose_variant` therefore tries each candidate
library in a SUBPROCESS that renders a tiny polarized scene, and only then sets
``DRJIT_LIBLLVM_PATH`` in this process. The verdict is cached per library file (path, size,
mtime) and Mitsuba version in ``~/.cache/nesp_s2l2/llvm_probe.json``
(``NESP_DATAGEN_CACHE`` overrides the folder).

Call :func:`choose_variant` BEFORE the first ``import mitsuba`` of the process.
"""

from __future__ import annotations

import glob
import json
import os
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from nesp_s2l2.io.atomic import write_json_atomic

__all__ = [
    "SCALAR_VARIANT",
    "LLVM_VARIANT",
    "llvm_candidates",
    "probe_llvm",
    "choose_variant",
    "set_variant",
]

SCALAR_VARIANT = "scalar_spectral_polarized"
LLVM_VARIANT = "llvm_ad_spectral_polarized"
MIN_LLVM_MAJOR = 17

_KNOWN_PATTERNS = (
    "/usr/lib/x86_64-linux-gnu/libLLVM-{v}.so",
    "/usr/lib/x86_64-linux-gnu/libLLVM.so.{v}*",
    "/usr/lib/aarch64-linux-gnu/libLLVM-{v}.so",
    "/usr/lib/aarch64-linux-gnu/libLLVM.so.{v}*",
    "/usr/lib/llvm-{v}/lib/libLLVM.so",
    "/usr/lib/llvm-{v}/lib/libLLVM-{v}.so",
    "/usr/lib64/libLLVM-{v}.so",
    "/usr/lib64/libLLVM.so.{v}*",
    "/opt/homebrew/opt/llvm@{v}/lib/libLLVM.dylib",
)
_VERSIONS = tuple(range(22, MIN_LLVM_MAJOR - 1, -1))

_PROBE = r"""
import mitsuba as mi
mi.set_variant("%s")
scene = mi.load_dict({
    "type": "scene",
    "integrator": {"type": "stokes", "nested": {"type": "path", "max_depth": 3}},
    "sensor": {"type": "perspective", "fov": 30,
               "film": {"type": "hdrfilm", "width": 4, "height": 4,
                        "rfilter": {"type": "box"}},
               "sampler": {"type": "independent", "sample_count": 2}},
    "light": {"type": "constant"},
    "ball": {"type": "sphere", "center": [0, 0, 3], "radius": 0.5,
             "bsdf": {"type": "conductor", "material": "Al"}},
})
import numpy as np
img = np.array(mi.render(scene))
assert img.shape == (4, 4, 15) and np.isfinite(img).all(), img.shape
print("ok")
"""


def _major(path: str) -> int | None:
    match = re.search(r"LLVM[-.@]?(?:so\.)?(\d+)", os.path.basename(path)) or re.search(
        r"llvm[-@](\d+)", path
    )
    return int(match.group(1)) if match else None


def llvm_candidates() -> list[str]:
    """libLLVM files to try: ``$DRJIT_LIBLLVM_PATH`` first, then known system paths
    (newest first, major version >= 17)."""
    found: list[str] = []
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if env:
        found.append(env)
    for v in _VERSIONS:
        for pattern in _KNOWN_PATTERNS:
            for path in sorted(glob.glob(pattern.format(v=v))):
                if os.path.isfile(path) and path not in found:
                    found.append(path)
    return [p for p in found if p == env or (_major(p) or 0) >= MIN_LLVM_MAJOR]


def _cache_file() -> Path:
    root = os.environ.get("NESP_DATAGEN_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "nesp_s2l2"
    )
    return Path(root) / "llvm_probe.json"


def _cache_key(path: str) -> str:
    st = os.stat(path)
    try:
        mitsuba_version = metadata.version("mitsuba")
    except metadata.PackageNotFoundError:
        mitsuba_version = "?"
    return f"{os.path.realpath(path)}|{st.st_size}|{int(st.st_mtime)}|{mitsuba_version}"


def probe_llvm(path: str, timeout: float = 180.0, use_cache: bool = True) -> bool:
    """True when Mitsuba's LLVM variant renders a tiny scene with this libLLVM (subprocess)."""
    if not os.path.isfile(path):
        return False
    key = _cache_key(path)
    cache_path = _cache_file()
    cache: dict[str, bool] = {}
    if use_cache and cache_path.is_file():
        try:
            cache = json.loads(cache_path.read_text())
        except (OSError, json.JSONDecodeError):
            cache = {}
        if key in cache:
            return bool(cache[key])
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=path)
    try:
        result = subprocess.run(
            [sys.executable, "-c", _PROBE % LLVM_VARIANT],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        ok = result.returncode == 0 and result.stdout.strip().endswith("ok")
    except subprocess.TimeoutExpired:
        ok = False
    cache[key] = ok
    try:
        write_json_atomic(cache_path, cache, indent=1)
    except OSError:
        pass
    return ok


def choose_variant(requested: str = "auto") -> tuple[str, str | None]:
    """Resolve ``"auto"`` (or a variant name) to (variant, libLLVM path or None).

    ``"auto"``: the LLVM variant with the first candidate library that passes
    :func:`probe_llvm`, else ``scalar_spectral_polarized``. An explicit ``llvm_*`` variant
    also needs a working library and raises ``RuntimeError`` without one. Sets
    ``DRJIT_LIBLLVM_PATH`` for this process when an LLVM variant is chosen.
    """
    if requested != "auto" and not requested.startswith("llvm_"):
        return requested, None
    for path in llvm_candidates():
        if probe_llvm(path):
            os.environ["DRJIT_LIBLLVM_PATH"] = path
            return (LLVM_VARIANT if requested == "auto" else requested), path
    if requested == "auto":
        return SCALAR_VARIANT, None
    raise RuntimeError(
        f"variant {requested!r} needs libLLVM >= {MIN_LLVM_MAJOR}; none of "
        f"{llvm_candidates() or 'the known paths'} works (set DRJIT_LIBLLVM_PATH, or use "
        f"--variant {SCALAR_VARIANT})"
    )


def set_variant(variant: str) -> str:
    """Import Mitsuba, activate ``variant`` (must be polarized) and return Mitsuba's version."""
    import mitsuba as mi

    if "polarized" not in variant:
        raise ValueError(f"variant: {variant!r} is not a polarized Mitsuba variant")
    if variant not in mi.variants():
        raise ValueError(f"variant: {variant!r} is not in this Mitsuba build ({mi.variants()})")
    mi.set_variant(variant)
    return str(mi.__version__)
