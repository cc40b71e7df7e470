"""Rigid transforms as 4x4 matrices and as (translation, axis-angle) 6-vectors.

Conventions
- A 4x4 ``T = [[R, t], [0, 0, 0, 1]]`` maps points as ``x' = R x + t``; ``se3_compose(T1, T2)``
  is ``T1 @ T2`` (apply ``T2`` first).
- A pose 6-vector is ``(tx, ty, tz, rx, ry, rz)``: the translation ``t`` itself, then the rotation
  vector of ``R``. It is *not* the se(3) exponential coordinates (there is no left-Jacobian ``V``
  applied to ``t``), so scaling a pose 6-vector scales ``t`` and the rotation angle linearly, as the
  constant-velocity row poses of the processed-format spec require.
"""

from __future__ import annotations

import torch

from .checks import check_broadcast, check_tensor
from .so3 import _axis_angle_to_matrix, _matrix_to_quaternion_wxyz, _quaternion_wxyz_to_axis_angle

__all__ = [
    "matrix_to_pose6",
    "pose6_compose",
    "pose6_inverse",
    "pose6_to_matrix",
    "se3_compose",
    "se3_inverse",
    "transform_points",
]


def _assemble(rot: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """``(..., 3, 3)``, ``(..., 3)`` -> ``(..., 4, 4)``."""
    top = torch.cat([rot, t[..., None]], dim=-1)
    bottom = torch.zeros((*top.shape[:-2], 1, 4), dtype=top.dtype, device=top.device)
    bottom[..., 0, 3] = 1.0
    return torch.cat([top, bottom], dim=-2)


def _pose6_to_rt(xi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    return _axis_angle_to_matrix(xi[..., 3:]), xi[..., :3]


def _rt_to_pose6(rot: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    aa = _quaternion_wxyz_to_axis_angle(_matrix_to_quaternion_wxyz(rot))
    return torch.cat([t, aa], dim=-1)


def pose6_to_matrix(xi: torch.Tensor) -> torch.Tensor:
    """Pose 6-vector ``(t, r)`` -> ``[[R(r), t], [0, 1]]``.

    Args:
        xi: ``(..., 6)`` = ``(tx, ty, tz, rx, ry, rz)``, finite.

    Returns:
        ``(..., 4, 4)``.
    """
    check_tensor("xi", xi, ("...", 6), finite=True, fn="pose6_to_matrix")
    return _assemble(*_pose6_to_rt(xi))


def matrix_to_pose6(T: torch.Tensor) -> torch.Tensor:
    """``[[R, t], [0, 1]]`` -> pose 6-vector ``(t, r)`` with ``|r|`` in ``[0, pi]``.

    Args:
        T: ``(..., 4, 4)`` rigid transforms (``R`` orthonormal; the last row is not read), finite.

    Returns:
        ``(..., 6)``.
    """
    check_tensor("T", T, ("...", 4, 4), finite=True, fn="matrix_to_pose6")
    return _rt_to_pose6(T[..., :3, :3], T[..., :3, 3])


def se3_compose(T1: torch.Tensor, T2: torch.Tensor) -> torch.Tensor:
    """``T1 @ T2`` (apply ``T2`` first), batch dims broadcast.

    Args:
        T1: ``(..., 4, 4)``, finite.
        T2: ``(..., 4, 4)``, finite.

    Returns:
        ``(..., 4, 4)``.
    """
    fn = "se3_compose"
    check_tensor("T1", T1, ("...", 4, 4), finite=True, fn=fn)
    check_tensor("T2", T2, ("...", 4, 4), finite=True, fn=fn)
    check_broadcast(("T1", "T2"), (T1.shape[:-2], T2.shape[:-2]), fn=fn)
    return T1 @ T2


def se3_inverse(T: torch.Tensor) -> torch.Tensor:
    """Closed-form inverse ``[[R^T, -R^T t], [0, 1]]``.

    Args:
        T: ``(..., 4, 4)`` rigid transforms, finite.

    Returns:
        ``(..., 4, 4)``.
    """
    check_tensor("T", T, ("...", 4, 4), finite=True, fn="se3_inverse")
    rt = T[..., :3, :3].transpose(-1, -2)
    return _assemble(rt, -(rt @ T[..., :3, 3:])[..., 0])


def pose6_compose(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Pose 6-vector of ``T(a) @ T(b)``: ``R = R_a R_b``, ``t = R_a t_b + t_a``.

    Args:
        a: ``(..., 6)``, finite.
        b: ``(..., 6)``, finite; batch dims broadcast with ``a``.

    Returns:
        ``(..., 6)`` with rotation angle in ``[0, pi]``.
    """
    fn = "pose6_compose"
    check_tensor("a", a, ("...", 6), finite=True, fn=fn)
    check_tensor("b", b, ("...", 6), finite=True, fn=fn)
    check_broadcast(("a", "b"), (a.shape[:-1], b.shape[:-1]), fn=fn)
    ra, ta = _pose6_to_rt(a)
    rb, tb = _pose6_to_rt(b)
    return _rt_to_pose6(ra @ rb, (ra @ tb[..., None])[..., 0] + ta)


def pose6_inverse(a: torch.Tensor) -> torch.Tensor:
    """Pose 6-vector of ``T(a)^-1``: ``(-R^T t, -r)`` (exact for the rotation part).

    Args:
        a: ``(..., 6)``, finite.

    Returns:
        ``(..., 6)``.
    """
    check_tensor("a", a, ("...", 6), finite=True, fn="pose6_inverse")
    rot, t = _pose6_to_rt(a)
    return torch.cat([-(rot.transpose(-1, -2) @ t[..., None])[..., 0], -a[..., 3:]], dim=-1)


def transform_points(T: torch.Tensor, X: torch.Tensor) -> torch.Tensor:
    """Apply ``x' = R x + t`` to a set of points.

    Args:
        T: ``(..., 4, 4)``, finite.
        X: ``(..., N, 3)``; ``T``'s batch dims broadcast with ``X``'s dims before ``N``.

    Returns:
        ``(..., N, 3)``.
    """
    fn = "transform_points"
    check_tensor("T", T, ("...", 4, 4), finite=True, fn=fn)
    check_tensor("X", X, ("...", "N", 3), fn=fn)
    check_broadcast(("T", "X"), (T.shape[:-2], X.shape[:-2]), fn=fn)
    return X @ T[..., :3, :3].transpose(-1, -2) + T[..., None, :3, 3]
