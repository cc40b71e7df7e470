"""Input validation shared by every function of ``src.geometry``.

One helper per kind of check, so that every error message has the same shape::

    rs_to_gs_flow: depth must have shape (B, H, W), got (3, 4)

A shape ``spec`` is a tuple whose entries are

- an ``int``: that dimension must have exactly this size;
- a ``str`` other than ``"..."``: a named dimension; the first tensor that binds it fixes its size
  for every later check that shares the same ``dims`` dictionary;
- ``"..."`` (first entry only): any number (zero or more) of leading batch dimensions.
"""

from __future__ import annotations

import operator
import sys
from collections.abc import Sequence

import torch

__all__ = [
    "check_broadcast",
    "check_finite",
    "check_float",
    "check_index",
    "check_intrinsics",
    "check_positive_int",
    "check_shape",
    "check_tensor",
    "format_spec",
]

Spec = Sequence[int | str]


def _caller(fn: str | None, depth: int = 2) -> str:
    """Name of the public function doing the check (``fn`` if given, else the caller's caller)."""
    return fn if fn is not None else sys._getframe(depth).f_code.co_name


def format_spec(spec: Spec, dims: dict[str, int] | None = None) -> str:
    """Render a shape spec as ``"(..., 3)"``; named dims already bound in ``dims`` are appended."""
    body = "(" + ", ".join(str(s) for s in spec) + ("," if len(spec) == 1 else "") + ")"
    bound = [f"{s}={dims[s]}" for s in spec if isinstance(s, str) and dims and s in dims]
    return body + (" with " + ", ".join(bound) if bound else "")


def check_shape(
    name: str,
    x: torch.Tensor,
    spec: Spec,
    dims: dict[str, int] | None = None,
    *,
    fn: str | None = None,
) -> dict[str, int]:
    """Check that tensor ``x`` (argument ``name``) matches ``spec``; return the named-dim bindings.

    Args:
        name: argument name used in the message.
        x: the tensor to check.
        spec: expected shape, e.g. ``("...", 3, 3)`` or ``("B", "H", "W")`` (see module docstring).
        dims: bindings of named dimensions shared between several checks; updated in place.
        fn: name of the public function for the message (default: the calling function's name).

    Returns:
        ``dims`` (a new dict if none was given) with the sizes bound by this check added.

    Raises:
        ValueError: "<fn>: <name> must have shape <spec>, got <shape>" (also for a non-tensor).
    """
    fn = _caller(fn)
    dims = {} if dims is None else dims
    if not isinstance(x, torch.Tensor):
        raise ValueError(
            f"{fn}: {name} must be a torch.Tensor of shape {format_spec(spec, dims)}, "
            f"got {type(x).__name__}"
        )
    shape = tuple(x.shape)
    ellipsis = len(spec) > 0 and spec[0] == "..."
    fixed = list(spec[1:] if ellipsis else spec)
    msg = f"{fn}: {name} must have shape {format_spec(spec, dims)}, got {shape}"
    if (ellipsis and len(shape) < len(fixed)) or (not ellipsis and len(shape) != len(fixed)):
        raise ValueError(msg)
    new: dict[str, int] = {}
    for want, got in zip(fixed, shape[len(shape) - len(fixed) :], strict=True):
        if isinstance(want, int):
            if got != want:
                raise ValueError(msg)
        else:
            known = dims.get(want, new.get(want))
            if known is not None and known != got:
                raise ValueError(msg)
            new[want] = got
    dims.update(new)
    return dims


def check_float(name: str, x: torch.Tensor, *, fn: str | None = None) -> None:
    """Raise ValueError unless ``x`` has a floating-point dtype."""
    if not x.is_floating_point():
        raise ValueError(f"{_caller(fn)}: {name} must be a floating-point tensor, got {x.dtype}")


def check_finite(name: str, x: torch.Tensor, *, fn: str | None = None) -> None:
    """Raise ValueError if ``x`` holds a NaN or infinite value (poses, intrinsics, distortion).

    Note: this reads the tensor (one host sync on GPU).
    """
    bad = ~torch.isfinite(x.detach())
    if bool(bad.any()):
        first = tuple(int(i) for i in torch.nonzero(bad)[0])
        raise ValueError(
            f"{_caller(fn)}: {name} must be finite, got {int(bad.sum())} non-finite value(s) "
            f"(first at index {first}: {x.detach()[first].item()})"
        )


def check_broadcast(
    names: Sequence[str], shapes: Sequence[Sequence[int]], *, fn: str | None = None
) -> torch.Size:
    """Return the broadcast of batch ``shapes`` of the arguments ``names``, or raise ValueError."""
    try:
        return torch.broadcast_shapes(*[tuple(s) for s in shapes])
    except RuntimeError:
        parts = ", ".join(f"{n} {tuple(s)}" for n, s in zip(names, shapes, strict=True))
        raise ValueError(f"{_caller(fn)}: batch dimensions must broadcast, got {parts}") from None


def check_index(name: str, idx: torch.Tensor, size: int, *, fn: str | None = None) -> None:
    """Raise ValueError unless ``idx`` is an integer tensor with all values in ``[0, size)``."""
    fn = _caller(fn)
    if idx.is_floating_point() or idx.is_complex() or idx.dtype == torch.bool:
        raise ValueError(f"{fn}: {name} must be an integer tensor, got {idx.dtype}")
    if idx.numel() == 0:
        return
    lo, hi = int(idx.min()), int(idx.max())
    if lo < 0 or hi >= size:
        raise ValueError(f"{fn}: {name} values must lie in [0, {size - 1}], got [{lo}, {hi}]")


def check_positive_int(name: str, n: object, *, minimum: int = 1, fn: str | None = None) -> int:
    """Return ``n`` as int if it is an integer (Python or numpy) >= ``minimum``, else ValueError."""
    try:
        value = None if isinstance(n, bool) else operator.index(n)  # type: ignore[arg-type]
    except TypeError:
        value = None
    if value is None or value < minimum:
        raise ValueError(f"{_caller(fn)}: {name} must be an integer >= {minimum}, got {n!r}")
    return value


def check_tensor(
    name: str,
    x: torch.Tensor,
    spec: Spec,
    dims: dict[str, int] | None = None,
    *,
    finite: bool = False,
    fn: str | None = None,
) -> dict[str, int]:
    """``check_shape`` + ``check_float`` (+ ``check_finite`` if ``finite``); returns bindings."""
    fn = _caller(fn)
    dims = check_shape(name, x, spec, dims, fn=fn)
    check_float(name, x, fn=fn)
    if finite:
        check_finite(name, x, fn=fn)
    return dims


def check_intrinsics(name: str, k: torch.Tensor, *, fn: str | None = None) -> None:
    """Raise ValueError unless ``k`` is a finite ``(..., 4)`` float tensor with ``fx, fy > 0``."""
    fn = _caller(fn)
    check_tensor(name, k, ("...", 4), finite=True, fn=fn)
    focal = k.detach()[..., :2]
    if bool((focal <= 0).any()):
        raise ValueError(
            f"{fn}: {name} must have positive focal lengths (fx, fy), got min {focal.min().item()}"
        )
