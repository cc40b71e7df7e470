"""Rotations: skew matrices, axis-angle (rotation vector), quaternions and 3x3 matrices.

All functions are batched over any leading dims ``...``, differentiable, and work in float32 and
float64.

Conventions
- Rotation matrices act on column vectors: ``x' = R x``.
- Axis-angle ``aa = theta * n`` (unit axis ``n``, angle ``theta`` in radians, right-handed), as
  ``cv2.Rodrigues`` and ``scipy.spatial.transform.Rotation.as_rotvec``.
- Quaternions are Hamilton quaternions; the position of the scalar part is in every function name:
  ``wxyz`` = scalar first, ``xyzw`` = scalar last (scipy's default ``as_quat()`` order).
  Quaternion inputs are normalised; quaternion outputs are unit with ``w >= 0``.
- ``matrix_to_axis_angle`` returns angles in ``[0, pi]``; at exactly ``pi`` both ``+aa`` and
  ``-aa`` are the same rotation and either may be returned.
"""

from __future__ import annotations

import torch

from .checks import check_tensor

__all__ = [
    "axis_angle_to_matrix",
    "matrix_to_axis_angle",
    "matrix_to_quaternion_wxyz",
    "matrix_to_quaternion_xyzw",
    "quaternion_wxyz_to_axis_angle",
    "quaternion_wxyz_to_matrix",
    "quaternion_xyzw_to_matrix",
    "skew",
]

# Below these squared magnitudes the closed forms are replaced by Taylor series. The series are
# truncated after the theta^4 term, so their error is below 1e-16 relative at the threshold, and the
# closed forms above it have no cancellation (sin(t)/t, sinc(t/2)^2, atan2(n, w)/n).
_SMALL_ANGLE2 = 1e-4
_SMALL_QVEC2 = 1e-10


def _skew(v: torch.Tensor) -> torch.Tensor:
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], dim=-1).reshape((*v.shape[:-1], 3, 3))


def skew(v: torch.Tensor) -> torch.Tensor:
    """Cross-product matrix: ``skew(v) @ w == cross(v, w)``.

    Args:
        v: ``(..., 3)``.

    Returns:
        ``(..., 3, 3)`` = ``[[0, -z, y], [z, 0, -x], [-y, x, 0]]``.
    """
    check_tensor("v", v, ("...", 3), fn="skew")
    return _skew(v)


def _axis_angle_to_matrix(aa: torch.Tensor) -> torch.Tensor:
    theta2 = (aa * aa).sum(-1)
    small = theta2 < _SMALL_ANGLE2
    theta = torch.where(small, torch.ones_like(theta2), theta2).sqrt()  # safe sqrt (grad at 0)
    half = 0.5 * theta
    # a = sin(t)/t, b = (1 - cos t)/t^2 = sinc(t/2)^2 / 2 (no cancellation)
    a = torch.where(small, 1.0 - theta2 / 6.0 * (1.0 - theta2 / 20.0), torch.sin(theta) / theta)
    b = torch.where(
        small, 0.5 - theta2 / 24.0 * (1.0 - theta2 / 30.0), 0.5 * (torch.sin(half) / half) ** 2
    )
    k = _skew(aa)
    eye = torch.eye(3, dtype=aa.dtype, device=aa.device)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def axis_angle_to_matrix(aa: torch.Tensor) -> torch.Tensor:
    """Rodrigues: ``R = I + sin(t)/t K + (1 - cos t)/t^2 K^2``, ``K = skew(aa)``, ``t = |aa|``.

    Numerically safe for all angles: Taylor series near 0 (finite gradients at exactly 0, where
    ``dR/daa_i = skew(e_i)``); any angle (also > pi) is accepted.

    Args:
        aa: ``(..., 3)`` rotation vectors (radians), finite.

    Returns:
        ``(..., 3, 3)`` rotation matrices.
    """
    check_tensor("aa", aa, ("...", 3), finite=True, fn="axis_angle_to_matrix")
    return _axis_angle_to_matrix(aa)


def _matrix_to_quaternion_wxyz(rot: torch.Tensor) -> torch.Tensor:
    # Shepperd's method: of the four candidate formulas use the one with the largest pivot
    # (4 w^2, 4 x^2, 4 y^2, 4 z^2). The pivots sum to 4, so the chosen one is >= 1 and its square
    # root and gradient are always finite; only the chosen candidate enters the graph.
    m = rot.reshape((*rot.shape[:-2], 9)).unbind(-1)
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = m
    pivots = torch.stack(
        [
            1.0 + m00 + m11 + m22,
            1.0 + m00 - m11 - m22,
            1.0 - m00 + m11 - m22,
            1.0 - m00 - m11 + m22,
        ],
        dim=-1,
    )
    cand = torch.stack(
        [
            torch.stack([pivots[..., 0], m21 - m12, m02 - m20, m10 - m01], dim=-1),
            torch.stack([m21 - m12, pivots[..., 1], m10 + m01, m02 + m20], dim=-1),
            torch.stack([m02 - m20, m10 + m01, pivots[..., 2], m21 + m12], dim=-1),
            torch.stack([m10 - m01, m02 + m20, m21 + m12, pivots[..., 3]], dim=-1),
        ],
        dim=-2,
    )  # (..., 4, 4): row i = 4 q_i * q
    best = pivots.detach().argmax(-1, keepdim=True)  # (..., 1)
    pivot = pivots.gather(-1, best)  # (..., 1)
    row = cand.gather(-2, best[..., None].expand((*best.shape[:-1], 1, 4))).squeeze(-2)
    q = row / (2.0 * pivot.sqrt())
    q = torch.where(q[..., :1] < 0, -q, q)
    return q / q.norm(dim=-1, keepdim=True)


def _quaternion_wxyz_to_matrix(q: torch.Tensor) -> torch.Tensor:
    q = q / q.norm(dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return torch.stack(
        [
            1 - 2 * (yy + zz),
            2 * (xy - wz),
            2 * (xz + wy),
            2 * (xy + wz),
            1 - 2 * (xx + zz),
            2 * (yz - wx),
            2 * (xz - wy),
            2 * (yz + wx),
            1 - 2 * (xx + yy),
        ],
        dim=-1,
    ).reshape((*q.shape[:-1], 3, 3))


def _quaternion_wxyz_to_axis_angle(q: torch.Tensor) -> torch.Tensor:
    q = q / q.norm(dim=-1, keepdim=True)
    q = torch.where(q[..., :1] < 0, -q, q)  # w >= 0: angle in [0, pi]
    w, v = q[..., 0], q[..., 1:]
    n2 = (v * v).sum(-1)
    small = n2 < _SMALL_QVEC2
    n = torch.where(small, torch.ones_like(n2), n2).sqrt()
    # aa = v * theta / |v| with theta = 2 atan2(|v|, w); Taylor 2/w (1 - n^2 / (3 w^2)) near 0
    # (w ~ 1 there).
    factor = torch.where(small, 2.0 / w * (1.0 - n2 / (3.0 * w * w)), 2.0 * torch.atan2(n, w) / n)
    return v * factor[..., None]


def _check_quaternion(name: str, q: torch.Tensor, fn: str) -> None:
    check_tensor(name, q, ("...", 4), finite=True, fn=fn)
    if bool((q.detach().norm(dim=-1) == 0).any()):
        raise ValueError(f"{fn}: {name} must have a non-zero norm, got a zero quaternion")


def matrix_to_axis_angle(rot: torch.Tensor) -> torch.Tensor:
    """Rotation matrix -> rotation vector with angle in ``[0, pi]``.

    Goes through the quaternion (Shepperd's method) and ``theta = 2 atan2(|q_xyz|, q_w)``, which is
    accurate near 0 and near pi (no ``acos`` of the trace). ``rot`` is assumed orthonormal.

    Args:
        rot: ``(..., 3, 3)`` rotation matrices, finite.

    Returns:
        ``(..., 3)`` rotation vectors.
    """
    check_tensor("rot", rot, ("...", 3, 3), finite=True, fn="matrix_to_axis_angle")
    return _quaternion_wxyz_to_axis_angle(_matrix_to_quaternion_wxyz(rot))


def quaternion_wxyz_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Quaternion ``(w, x, y, z)`` (normalised here) -> rotation matrix.

    Args:
        q: ``(..., 4)`` scalar-first quaternions, finite, non-zero.

    Returns:
        ``(..., 3, 3)``.
    """
    _check_quaternion("q", q, "quaternion_wxyz_to_matrix")
    return _quaternion_wxyz_to_matrix(q)


def matrix_to_quaternion_wxyz(rot: torch.Tensor) -> torch.Tensor:
    """Rotation matrix -> unit quaternion ``(w, x, y, z)`` with ``w >= 0``.

    Args:
        rot: ``(..., 3, 3)`` rotation matrices, finite.

    Returns:
        ``(..., 4)`` scalar-first quaternions.
    """
    check_tensor("rot", rot, ("...", 3, 3), finite=True, fn="matrix_to_quaternion_wxyz")
    return _matrix_to_quaternion_wxyz(rot)


def quaternion_xyzw_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Quaternion ``(x, y, z, w)`` (scipy's ``as_quat()`` order; normalised here) -> matrix.

    Args:
        q: ``(..., 4)`` scalar-last quaternions, finite, non-zero.

    Returns:
        ``(..., 3, 3)``.
    """
    _check_quaternion("q", q, "quaternion_xyzw_to_matrix")
    return _quaternion_wxyz_to_matrix(torch.roll(q, 1, dims=-1))


def matrix_to_quaternion_xyzw(rot: torch.Tensor) -> torch.Tensor:
    """Rotation matrix -> unit quaternion ``(x, y, z, w)`` with ``w >= 0``.

    Args:
        rot: ``(..., 3, 3)`` rotation matrices, finite.

    Returns:
        ``(..., 4)`` scalar-last quaternions.
    """
    check_tensor("rot", rot, ("...", 3, 3), finite=True, fn="matrix_to_quaternion_xyzw")
    return torch.roll(_matrix_to_quaternion_wxyz(rot), -1, dims=-1)


def quaternion_wxyz_to_axis_angle(q: torch.Tensor) -> torch.Tensor:
    """Quaternion ``(w, x, y, z)`` (normalised here) -> rotation vector, angle in ``[0, pi]``.

    Args:
        q: ``(..., 4)`` scalar-first quaternions, finite, non-zero.

    Returns:
        ``(..., 3)``.
    """
    _check_quaternion("q", q, "quaternion_wxyz_to_axis_angle")
    return _quaternion_wxyz_to_axis_angle(q)
