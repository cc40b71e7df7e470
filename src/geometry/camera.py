"""Pinhole and Kalibr-equidistant (OpenCV ``cv2.fisheye``) camera models.

Conventions
- Pixel coordinates ``(u, v)``: ``u`` = column (x), ``v`` = row (y); pixel centres at integer
  coordinates (OpenCV's convention). Grids are ``(..., H, W, 2)`` with the last dim ``(u, v)``.
- Intrinsics are 4-vectors ``(fx, fy, cx, cy)``; ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``.
- Normalised coordinates are ``(x / z, y / z)`` of a camera-frame point (z forward).
- Equidistant distortion ``D = (k1, k2, k3, k4)``: with ``r = |(x, y)|`` and ``theta = atan(r)``,
  ``theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)`` and the distorted
  normalised point is ``(x, y) * theta_d / r`` (identical to ``cv2.fisheye`` with zero skew).
- Radial-tangential distortion ``D = (k1, k2, p1, p2[, k3])`` (OpenCV's ``cv2.projectPoints``
  with its first four or five coefficients, Kalibr's ``radtan``): with ``r2 = x^2 + y^2``,
  ``x_d = x (1 + k1 r2 + k2 r2^2 + k3 r2^3) + 2 p1 x y + p2 (r2 + 2 x^2)`` and
  ``y_d = y (1 + k1 r2 + k2 r2^2 + k3 r2^3) + p1 (r2 + 2 y^2) + 2 p2 x y``.
- Batch dims: ``k`` / ``D`` broadcast against the point dims, so for points ``(B, N, 3)`` pass
  ``k[:, None, :]`` (``(B, 1, 4)``); a single ``(4,)`` vector applies to all points.
"""

from __future__ import annotations

import math

import torch

from .checks import (
    check_broadcast,
    check_intrinsics,
    check_positive_int,
    check_shape,
    check_tensor,
)

__all__ = [
    "LENS_MODELS",
    "check_lens",
    "fisheye_distort_normalized",
    "fisheye_project",
    "fisheye_undistort_normalized",
    "fisheye_unproject",
    "intrinsics_to_matrix",
    "lens_project",
    "lens_unproject",
    "pinhole_project",
    "pinhole_unproject",
    "pixel_grid",
    "radtan_distort_normalized",
    "radtan_undistort_normalized",
]

# Squared radius below which the distortion scale factors use their first-order Taylor series
# (the neglected r^4 term is < 1e-19 there); avoids 0/0 and keeps gradients finite at r = 0.
_SMALL_R2 = 1e-10
FISHEYE_NEWTON_ITERS = 10  # at most; the TUM lenses converge to ~1e-16 rad in 2-3 steps
RADTAN_NEWTON_ITERS = 20  # at most; mild lenses converge in 3-5 steps


def intrinsics_to_matrix(k: torch.Tensor) -> torch.Tensor:
    """``(fx, fy, cx, cy)`` -> ``K``.

    Args:
        k: ``(..., 4)``, finite, ``fx, fy > 0``.

    Returns:
        ``(..., 3, 3)``.
    """
    check_intrinsics("k", k, fn="intrinsics_to_matrix")
    fx, fy, cx, cy = k.unbind(-1)
    o, i = torch.zeros_like(fx), torch.ones_like(fx)
    return torch.stack([fx, o, cx, o, fy, cy, o, o, i], dim=-1).reshape((*k.shape[:-1], 3, 3))


def pixel_grid(
    H: int, W: int, dtype: torch.dtype = torch.float32, device: torch.device | str | None = None
) -> torch.Tensor:
    """Pixel centres ``(u, v)`` of an ``H x W`` image.

    Returns:
        ``(H, W, 2)`` with ``grid[v, u] = (u, v)``.
    """
    H = check_positive_int("H", H, fn="pixel_grid")
    W = check_positive_int("W", W, fn="pixel_grid")
    v, u = torch.meshgrid(
        torch.arange(H, dtype=dtype, device=device),
        torch.arange(W, dtype=dtype, device=device),
        indexing="ij",
    )
    return torch.stack([u, v], dim=-1)


def pinhole_project(X: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """``u = fx x / z + cx``, ``v = fy y / z + cy`` (no z > 0 test: points behind project too).

    Args:
        X: ``(..., 3)`` camera-frame points.
        k: ``(..., 4)`` intrinsics, broadcast against ``X.shape[:-1]`` (see module docstring).

    Returns:
        ``(..., 2)`` pixels.
    """
    fn = "pinhole_project"
    check_tensor("X", X, ("...", 3), fn=fn)
    check_intrinsics("k", k, fn=fn)
    check_broadcast(("X", "k"), (X.shape[:-1], k.shape[:-1]), fn=fn)
    return X[..., :2] / X[..., 2:] * k[..., :2] + k[..., 2:]


def _normalize(uv: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    return (uv - k[..., 2:]) / k[..., :2]


def pinhole_unproject(uv: torch.Tensor, depth: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """Back-project pixels at z-depth ``d``: ``X = d K^-1 [u, v, 1]^T`` (so ``X_z == d``).

    Args:
        uv: ``(..., 2)`` pixels.
        depth: ``(...)`` z-depths (NaN propagates).
        k: ``(..., 4)`` intrinsics; ``uv.shape[:-1]``, ``depth.shape``, ``k.shape[:-1]`` broadcast.

    Returns:
        ``(..., 3)`` camera-frame points.
    """
    fn = "pinhole_unproject"
    check_tensor("uv", uv, ("...", 2), fn=fn)
    check_tensor("depth", depth, ("...",), fn=fn)
    check_intrinsics("k", k, fn=fn)
    check_broadcast(("uv", "depth", "k"), (uv.shape[:-1], depth.shape, k.shape[:-1]), fn=fn)
    xy = _normalize(uv, k)
    ray = torch.cat([xy, torch.ones_like(xy[..., :1])], dim=-1)
    return depth[..., None] * ray


def _poly(theta2: torch.Tensor, D: torch.Tensor) -> torch.Tensor:
    """``1 + k1 t2 + k2 t2^2 + k3 t2^3 + k4 t2^4``."""
    k1, k2, k3, k4 = D.unbind(-1)
    return 1.0 + theta2 * (k1 + theta2 * (k2 + theta2 * (k3 + theta2 * k4)))


def _norm2(xy: torch.Tensor) -> torch.Tensor:
    """``x^2 + y^2`` of ``(..., 2)`` points (two elementwise products: on the CPU several times
    faster than a reduction over the last axis of size 2)."""
    x, y = xy.unbind(-1)
    return x * x + y * y


def _fisheye_distort(xy: torch.Tensor, D: torch.Tensor) -> torch.Tensor:
    r2 = _norm2(xy)
    small = r2 < _SMALL_R2
    r = torch.where(small, torch.ones_like(r2), r2).sqrt()
    theta = torch.atan(r)
    # scale = theta_d / r; near 0: (1 - r^2/3)(1 + k1 r^2) ~ 1 + (k1 - 1/3) r^2
    scale = torch.where(
        small, 1.0 + (D[..., 0] - 1.0 / 3.0) * r2, theta / r * _poly(theta * theta, D)
    )
    return xy * scale[..., None]


def _fisheye_undistort(xy_d: torch.Tensor, D: torch.Tensor, iters: int) -> torch.Tensor:
    r2 = _norm2(xy_d)
    small = r2 < _SMALL_R2
    theta_d = torch.where(small, torch.ones_like(r2), r2).sqrt()
    k1, k2, k3, k4 = D.unbind(-1)

    def residual_and_slope(th: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        t2 = th * th
        f = th * _poly(t2, D) - theta_d
        fp = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))
        return f, fp

    # Newton on theta without autograd, then one differentiable step from the converged value:
    # its derivative is the implicit-function gradient (-df/dparam / f').
    eps = torch.finfo(theta_d.dtype).eps
    with torch.no_grad():
        th = theta_d.detach()
        done_tol = 4.0 * eps * (1.0 + th)
        for _ in range(iters):
            f, fp = residual_and_slope(th)
            if bool((f.abs() <= done_tol).all()):  # all converged: stop early (one sync per step)
                break
            th = th - f / fp
    f, fp = residual_and_slope(th.detach())
    theta = th.detach() - f / fp
    # converged: Newton is quadratic, so |f| <= sqrt(eps) before the last step means ~eps after it
    tol = math.sqrt(eps) * (1.0 + theta_d.detach())
    valid = (f.detach().abs() <= tol) & (theta >= 0) & (theta < 0.5 * math.pi) & (fp > 0)
    theta = torch.where(valid, theta, torch.ones_like(theta))  # keeps the graph finite
    t2 = theta * theta
    # scale = tan(theta) / theta_d = (tan(theta) / theta) / poly(theta^2) at the root
    tan_over = torch.where(
        t2 < _SMALL_R2, 1.0 + t2 / 3.0, torch.tan(theta) / torch.where(t2 < _SMALL_R2, 1.0, theta)
    )
    scale = torch.where(small, 1.0 + (1.0 / 3.0 - k1) * r2, tan_over / _poly(t2, D))
    scale = torch.where(valid | small, scale, torch.full_like(scale, math.nan))
    return xy_d * scale[..., None]


def fisheye_distort_normalized(xy: torch.Tensor, D: torch.Tensor) -> torch.Tensor:
    """Undistorted normalised point -> distorted normalised point (equidistant model).

    Args:
        xy: ``(..., 2)`` undistorted normalised coordinates ``(x/z, y/z)``.
        D: ``(..., 4)`` = ``(k1, k2, k3, k4)``, finite, broadcast against ``xy.shape[:-1]``.

    Returns:
        ``(..., 2)`` = ``xy * theta_d / r``.
    """
    fn = "fisheye_distort_normalized"
    check_tensor("xy", xy, ("...", 2), fn=fn)
    check_tensor("D", D, ("...", 4), finite=True, fn=fn)
    check_broadcast(("xy", "D"), (xy.shape[:-1], D.shape[:-1]), fn=fn)
    return _fisheye_distort(xy, D)


def fisheye_undistort_normalized(
    xy_d: torch.Tensor, D: torch.Tensor, iters: int = FISHEYE_NEWTON_ITERS
) -> torch.Tensor:
    """Distorted normalised point -> undistorted normalised point.

    Solves ``theta (1 + k1 theta^2 + ... + k4 theta^8) = theta_d = |xy_d|`` for ``theta`` with
    at most ``iters`` Newton steps from ``theta = theta_d`` (fewer once every point has converged
    to ~4 eps); gradients are those of the exact root.
    Points where Newton has not converged, whose root is not in ``[0, pi/2)``, or where the model
    is not monotonic give NaN.

    Args:
        xy_d: ``(..., 2)`` distorted normalised coordinates.
        D: ``(..., 4)`` distortion, finite, broadcast against ``xy_d.shape[:-1]``.
        iters: Newton iterations (>= 1).

    Returns:
        ``(..., 2)`` = ``xy_d * tan(theta) / theta_d``.
    """
    fn = "fisheye_undistort_normalized"
    check_tensor("xy_d", xy_d, ("...", 2), fn=fn)
    check_tensor("D", D, ("...", 4), finite=True, fn=fn)
    check_broadcast(("xy_d", "D"), (xy_d.shape[:-1], D.shape[:-1]), fn=fn)
    iters = check_positive_int("iters", iters, fn=fn)
    return _fisheye_undistort(xy_d, D, iters)


def fisheye_project(X: torch.Tensor, k: torch.Tensor, D: torch.Tensor) -> torch.Tensor:
    """Camera-frame point -> distorted pixel (as ``cv2.fisheye.projectPoints``, zero skew).

    Args:
        X: ``(..., 3)`` camera-frame points (normalised by z; z > 0 expected).
        k: ``(..., 4)`` intrinsics, broadcast against ``X.shape[:-1]``.
        D: ``(..., 4)`` distortion, broadcast likewise.

    Returns:
        ``(..., 2)`` pixels.
    """
    fn = "fisheye_project"
    check_tensor("X", X, ("...", 3), fn=fn)
    check_intrinsics("k", k, fn=fn)
    check_tensor("D", D, ("...", 4), finite=True, fn=fn)
    check_broadcast(("X", "k", "D"), (X.shape[:-1], k.shape[:-1], D.shape[:-1]), fn=fn)
    xy_d = _fisheye_distort(X[..., :2] / X[..., 2:], D)
    return xy_d * k[..., :2] + k[..., 2:]


def fisheye_unproject(
    uv: torch.Tensor, k: torch.Tensor, D: torch.Tensor, iters: int = FISHEYE_NEWTON_ITERS
) -> torch.Tensor:
    """Distorted pixel -> unit-z ray ``(x, y, 1)`` with ``fisheye_project(ray, k, D) == uv``.

    Args:
        uv: ``(..., 2)`` pixels.
        k: ``(..., 4)`` intrinsics, broadcast against ``uv.shape[:-1]``.
        D: ``(..., 4)`` distortion, broadcast likewise.
        iters: Newton iterations (see ``fisheye_undistort_normalized``).

    Returns:
        ``(..., 3)`` rays (NaN where the model has no valid inverse).
    """
    fn = "fisheye_unproject"
    check_tensor("uv", uv, ("...", 2), fn=fn)
    check_intrinsics("k", k, fn=fn)
    check_tensor("D", D, ("...", 4), finite=True, fn=fn)
    check_broadcast(("uv", "k", "D"), (uv.shape[:-1], k.shape[:-1], D.shape[:-1]), fn=fn)
    iters = check_positive_int("iters", iters, fn=fn)
    xy = _fisheye_undistort(_normalize(uv, k), D, iters)
    return torch.cat([xy, torch.ones_like(xy[..., :1])], dim=-1)


def _radtan_distort(xy: torch.Tensor, D: torch.Tensor) -> torch.Tensor:
    x, y = xy.unbind(-1)
    k1, k2, p1, p2 = D[..., :4].unbind(-1)
    r2 = x * x + y * y
    poly = k1 + r2 * (k2 + r2 * D[..., 4]) if D.shape[-1] == 5 else k1 + r2 * k2
    radial = 1.0 + r2 * poly
    xy2 = 2.0 * x * y
    xd = x * radial + p1 * xy2 + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + p2 * xy2
    return torch.stack([xd, yd], dim=-1)


def radtan_distort_normalized(xy: torch.Tensor, D: torch.Tensor) -> torch.Tensor:
    """Undistorted normalised point -> distorted normalised point (radial-tangential model, see
    the module Conventions; as ``cv2.projectPoints`` with 4 or 5 coefficients).

    Args:
        xy: ``(..., 2)`` undistorted normalised coordinates ``(x/z, y/z)``.
        D: ``(..., 4)`` ``(k1, k2, p1, p2)`` or ``(..., 5)`` with ``k3``, finite, broadcast
            against ``xy.shape[:-1]``.

    Returns:
        ``(..., 2)`` distorted normalised coordinates.
    """
    fn = "radtan_distort_normalized"
    check_tensor("xy", xy, ("...", 2), fn=fn)
    _check_radtan(D, fn)
    check_broadcast(("xy", "D"), (xy.shape[:-1], D.shape[:-1]), fn=fn)
    return _radtan_distort(xy, D)


def _check_radtan(D: torch.Tensor, fn: str) -> None:
    if not isinstance(D, torch.Tensor) or D.ndim < 1 or D.shape[-1] not in (4, 5):
        got = tuple(D.shape) if isinstance(D, torch.Tensor) else type(D).__name__
        raise ValueError(f"{fn}: D must have shape (..., 4) or (..., 5), got {got}")
    check_tensor("D", D, ("...", D.shape[-1]), finite=True, fn=fn)


def _radtan_jacobian(xy: torch.Tensor, D: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """``(a, b, c, d)``: the Jacobian ``[[a, b], [c, d]]`` of :func:`_radtan_distort` at ``xy``."""
    x, y = xy.unbind(-1)
    k1, k2, p1, p2 = D[..., :4].unbind(-1)
    k3 = D[..., 4] if D.shape[-1] == 5 else torch.zeros_like(k1)
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    dradial = 2.0 * (k1 + r2 * (2.0 * k2 + r2 * 3.0 * k3))  # d radial / d r2, times 2
    a = radial + x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
    b = x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
    c = x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
    d = radial + y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
    return a, b, c, d


def _radtan_undistort(xy_d: torch.Tensor, D: torch.Tensor, iters: int) -> torch.Tensor:
    # Newton on the 2 x 2 system distort(xy) = xy_d without autograd, then one differentiable
    # step from the converged point (its derivative is the implicit-function gradient).
    eps = torch.finfo(xy_d.dtype).eps

    def step(xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        f = _radtan_distort(xy, D) - xy_d
        a, b, c, d = _radtan_jacobian(xy, D)
        det = a * d - b * c
        safe = torch.where(det.abs() > 0, det, torch.ones_like(det))
        fx, fy = f.unbind(-1)
        delta = torch.stack([(d * fx - b * fy) / safe, (a * fy - c * fx) / safe], dim=-1)
        return f, delta, det

    with torch.no_grad():
        xy = xy_d.detach().clone()
        scale = 1.0 + xy_d.detach().abs().amax(-1)
        for _ in range(iters):
            f, delta, _ = step(xy)
            if bool((f.abs().amax(-1) <= 4.0 * eps * scale).all()):
                break
            xy = xy - delta
    f, delta, det = step(xy.detach())
    out = xy.detach() - delta
    tol = math.sqrt(eps) * scale
    # a root where the model folds over (det <= 0) is not the lens's inverse
    valid = (f.detach().abs().amax(-1) <= tol) & (det.detach() > 0)
    return torch.where(valid[..., None], out, torch.full_like(out, math.nan))


def radtan_undistort_normalized(
    xy_d: torch.Tensor, D: torch.Tensor, iters: int = RADTAN_NEWTON_ITERS
) -> torch.Tensor:
    """Distorted normalised point -> undistorted normalised point (radial-tangential model, the
    inverse of :func:`radtan_distort_normalized`; as ``cv2.undistortPoints`` run to convergence).

    Solves ``distort(xy) = xy_d`` with at most ``iters`` Newton steps (2 x 2 Jacobian) from
    ``xy = xy_d`` (fewer once every point has converged to ~4 eps); gradients are those of the
    exact root. Points where Newton has not converged, or whose root lies where the model folds
    over (Jacobian determinant <= 0: not the lens's inverse), give NaN.

    Args:
        xy_d: ``(..., 2)`` distorted normalised coordinates.
        D: ``(..., 4)`` ``(k1, k2, p1, p2)`` or ``(..., 5)`` with ``k3``, finite, broadcast
            against ``xy_d.shape[:-1]``.
        iters: Newton iterations (>= 1).

    Returns:
        ``(..., 2)`` undistorted normalised coordinates.
    """
    fn = "radtan_undistort_normalized"
    check_tensor("xy_d", xy_d, ("...", 2), fn=fn)
    _check_radtan(D, fn)
    check_broadcast(("xy_d", "D"), (xy_d.shape[:-1], D.shape[:-1]), fn=fn)
    iters = check_positive_int("iters", iters, fn=fn)
    return _radtan_undistort(xy_d, D, iters)


LENS_MODELS = ("none", "radtan", "equidistant")
"""The lens models of :func:`lens_project` (Kalibr's ``pinhole-none|radtan|equi``)."""


def check_lens(k: torch.Tensor, model: str, D: torch.Tensor, fn: str = "check_lens") -> None:
    """Validate the parameters of :func:`lens_project` once (intrinsics ``(4,)`` finite with
    ``fx, fy > 0``; ``D`` finite with the model's coefficient count: none 0, radtan 4 or 5,
    equidistant 4).

    Raises:
        ValueError: naming ``fn`` and what is wrong.
    """
    check_tensor("k", k, (4,), fn=fn)
    check_intrinsics("k", k, fn=fn)
    if model not in LENS_MODELS:
        raise ValueError(f"{fn}: model must be one of {list(LENS_MODELS)}, got {model!r}")
    n = D.shape[-1] if isinstance(D, torch.Tensor) and D.ndim else 0
    if model == "none":
        if isinstance(D, torch.Tensor) and D.numel():
            raise ValueError(f"{fn}: model 'none' takes no distortion, got {tuple(D.shape)}")
    elif model == "radtan":
        _check_radtan(D, fn)
    elif n != 4 or D.ndim != 1:
        raise ValueError(f"{fn}: the equidistant model needs D of shape (4,), got {tuple(D.shape)}")
    else:
        check_tensor("D", D, (4,), finite=True, fn=fn)


def lens_project(X: torch.Tensor, k: torch.Tensor, model: str, D: torch.Tensor) -> torch.Tensor:
    """Camera-frame points -> pixels of a pinhole camera with the lens ``model``
    (:data:`LENS_MODELS`: ``none`` = :func:`pinhole_project`, ``radtan`` =
    :func:`radtan_distort_normalized`, ``equidistant`` = :func:`fisheye_project`), as
    ``cv2.projectPoints`` / ``cv2.fisheye.projectPoints``.

    Only the shape of ``X`` is checked here (no synchronising value checks: it runs in inner
    loops); validate ``k``, ``model`` and ``D`` once with :func:`check_lens`.

    Args:
        X: ``(..., 3)`` points, z > 0 expected.
        k: ``(4,)`` intrinsics.
        model: the lens model.
        D: ``(n,)`` its coefficients (``(0,)`` for ``none``).

    Returns:
        ``(..., 2)`` pixels.
    """
    check_shape("X", X, ("...", 3), fn="lens_project")
    xy = X[..., :2] / X[..., 2:]
    if model == "equidistant":
        xy = _fisheye_distort(xy, D)
    elif model == "radtan":
        xy = _radtan_distort(xy, D)
    elif model != "none":
        raise ValueError(f"lens_project: model must be one of {list(LENS_MODELS)}, got {model!r}")
    return xy * k[:2] + k[2:]


def lens_unproject(uv: torch.Tensor, k: torch.Tensor, model: str, D: torch.Tensor) -> torch.Tensor:
    """Pixels -> unit-z rays ``(x, y, 1)`` of a pinhole camera with the lens ``model``
    (:data:`LENS_MODELS`), the inverse of :func:`lens_project`: ``none`` =
    :func:`pinhole_unproject` at depth 1, ``radtan`` = :func:`radtan_undistort_normalized`,
    ``equidistant`` = :func:`fisheye_unproject`.

    Args:
        uv: ``(..., 2)`` pixels.
        k: ``(4,)`` intrinsics; ``model``, ``D`` as :func:`check_lens` validates them (checked
            here: this is no inner-loop function).

    Returns:
        ``(..., 3)`` rays (NaN where the model has no valid inverse).
    """
    fn = "lens_unproject"
    check_tensor("uv", uv, ("...", 2), fn=fn)
    check_lens(k, model, D, fn=fn)
    xy_d = _normalize(uv, k)
    if model == "equidistant":
        xy = _fisheye_undistort(xy_d, D, FISHEYE_NEWTON_ITERS)
    elif model == "radtan":
        xy = _radtan_undistort(xy_d, D, RADTAN_NEWTON_ITERS)
    else:
        xy = xy_d
    return torch.cat([xy, torch.ones_like(xy[..., :1])], dim=-1)
