"""Array plumbing and input validation shared by the math core.

Every public math function accepts numpy arrays or torch tensors. numpy in gives numpy out;
torch in gives torch out (same device, autograd intact). Inputs are promoted to one common
floating dtype (float64 for integer input).

Validation (``validate=True``, the default) raises ``ValueError`` naming the argument for
wrong trailing dimensions, batch shapes that do not broadcast, non-finite values, and frames
that are not orthonormal or not right-handed. Shape checks are always done (they are free);
hot paths may pass ``validate=False`` to skip the value checks, which cost a reduction over
the whole batch.

Frame tolerance: a frame ``F`` (columns x, y, z) is accepted when
``max |F^T F - I| <= tol`` and ``det F > 0``, with ``tol = FRAME_TOL[dtype]``:
1e-6 for float64, 1e-4 for float32, 1e-2 for half precision.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np
import torch

FRAME_TOL: dict[torch.dtype, float] = {
    torch.float64: 1e-6,
    torch.float32: 1e-4,
    torch.float16: 1e-2,
    torch.bfloat16: 1e-2,
}

F = TypeVar("F", bound=Callable[..., Any])


def _to_numpy(value: Any) -> Any:
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().numpy()
    if isinstance(value, tuple):
        return tuple(_to_numpy(v) for v in value)
    return value


def array_function(fn: F) -> F:
    """Decorator: accept numpy/torch/array-likes, return numpy when any input was numpy.

    Positional and keyword arguments that are ``np.ndarray`` (or lists/tuples of numbers)
    are turned into tensors; all tensor arguments are promoted to one floating dtype.
    """

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        saw_numpy = False
        tensors: list[torch.Tensor] = []

        def convert(value: Any) -> Any:
            nonlocal saw_numpy
            if isinstance(value, np.ndarray) or (
                isinstance(value, (list, tuple)) and value and _is_numeric_sequence(value)
            ):
                saw_numpy = True
                arr = np.asarray(value)
                if not np.issubdtype(arr.dtype, np.floating):
                    arr = arr.astype(np.float64)
                value = torch.from_numpy(np.ascontiguousarray(arr))
            if isinstance(value, torch.Tensor):
                tensors.append(value)
            return value

        args = tuple(convert(a) for a in args)
        kwargs = {k: convert(v) for k, v in kwargs.items()}
        if tensors:
            dtype = _common_float_dtype(tensors)
            args = tuple(_cast(a, dtype) for a in args)
            kwargs = {k: _cast(v, dtype) for k, v in kwargs.items()}
        out = fn(*args, **kwargs)
        return _to_numpy(out) if saw_numpy else out

    return wrapper  # type: ignore[return-value]


def _is_numeric_sequence(value: Sequence[Any]) -> bool:
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError):
        return False
    return arr.dtype.kind in "biuf"


def _common_float_dtype(tensors: list[torch.Tensor]) -> torch.dtype:
    dtype: torch.dtype | None = None
    for t in tensors:
        d = t.dtype if t.is_floating_point() else torch.float64
        dtype = d if dtype is None else torch.promote_types(dtype, d)
    assert dtype is not None
    return dtype


def _cast(value: Any, dtype: torch.dtype) -> Any:
    if isinstance(value, torch.Tensor) and value.dtype != dtype:
        return value.to(dtype)
    return value


def check_trailing(name: str, t: torch.Tensor, dims: tuple[int, ...], expected: str) -> None:
    """Raise if ``t`` does not end in ``dims``; ``expected`` is the human-readable shape."""
    if not isinstance(t, torch.Tensor):
        raise ValueError(f"{name}: expected an array of shape {expected}, got {type(t).__name__}")
    n = len(dims)
    if t.dim() < n or tuple(t.shape[t.dim() - n :]) != dims:
        raise ValueError(f"{name}: expected shape {expected}, got {tuple(t.shape)}")


def broadcast_batch(named: dict[str, tuple[torch.Tensor, int]]) -> torch.Size:
    """Broadcast the batch shapes (all but the last ``k`` dims) of several tensors.

    ``named`` maps argument name -> (tensor, number of trailing non-batch dims).
    """
    shapes = {name: tuple(t.shape[: t.dim() - k]) for name, (t, k) in named.items()}
    try:
        return torch.broadcast_shapes(*shapes.values())
    except RuntimeError:
        desc = ", ".join(f"{n} batch {s}" for n, s in shapes.items())
        raise ValueError(f"batch shapes do not broadcast: {desc}") from None


def check_finite(name: str, t: torch.Tensor) -> None:
    if not bool(torch.isfinite(t).all()):
        bad = int((~torch.isfinite(t)).sum())
        raise ValueError(f"{name}: {bad} non-finite value(s) (NaN or inf)")


def check_frame(name: str, frame: torch.Tensor, validate: bool = True) -> None:
    """Check a ``(..., 3, 3)`` frame (columns x, y, z): shape always, values if ``validate``."""
    check_trailing(name, frame, (3, 3), "(..., 3, 3) with columns x, y, z")
    if not validate or frame.numel() == 0:
        return
    check_finite(name, frame)
    f = frame.detach()
    tol = FRAME_TOL.get(f.dtype, 1e-2)
    # max |F^T F − I| and det F = (x × y)·z from the nine entries (elementwise: ~10× faster
    # than a batched 3×3 matmul and LU determinant on CPU).
    (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = (row.unbind(-1) for row in f.unbind(-2))

    def dot(a: tuple[torch.Tensor, ...], b: tuple[torch.Tensor, ...]) -> torch.Tensor:
        return torch.addcmul(torch.addcmul(a[0] * b[0], a[1], b[1]), a[2], b[2])

    x, y, z = (x0, x1, x2), (y0, y1, y2), (z0, z1, z2)
    gram_err = torch.stack(
        (
            (dot(x, x) - 1).abs().amax(),
            (dot(y, y) - 1).abs().amax(),
            (dot(z, z) - 1).abs().amax(),
            dot(x, y).abs().amax(),
            dot(x, z).abs().amax(),
            dot(y, z).abs().amax(),
        )
    )
    err = float(gram_err.amax())
    if err > tol:
        raise ValueError(
            f"{name}: frame is not orthonormal (max |F^T F - I| = {err:.3g} > {tol:g})"
        )
    cross = (
        torch.addcmul(x1 * y2, x2, y1, value=-1),
        torch.addcmul(x2 * y0, x0, y2, value=-1),
        torch.addcmul(x0 * y1, x1, y0, value=-1),
    )
    if bool((dot(cross, z) <= 0).any()):
        raise ValueError(f"{name}: frame is not right-handed (det F <= 0; need x × y = z)")


def check_direction(name: str, d: torch.Tensor, validate: bool = True) -> None:
    """Check a ``(..., 3)`` direction: shape always; finite and non-zero if ``validate``."""
    check_trailing(name, d, (3,), "(..., 3)")
    if not validate or d.numel() == 0:
        return
    check_finite(name, d)
    if bool((torch.linalg.vector_norm(d.detach(), dim=-1) == 0).any()):
        raise ValueError(f"{name}: zero-length direction vector(s)")
