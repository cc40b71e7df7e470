"""The simulated rig: the real TUM-RS calibration (``docs/formats.md``), scaled to any size and
aspect, with any field of view and lens (``docs/simulator.md``, "Cameras").

Conventions
- ``T_cam_imu`` maps IMU-frame points into the camera frame; ``T_world_cam = T_world_imu @
  inv(T_cam_imu)``.
- Scaling a calibration to ``W x H`` (``s_x = W / 1280``, ``s_y = H / 1024``) keeps pixel centres
  at integer coordinates and the principal point's relative position: ``c_x' = s_x (c_x + 0.5) -
  0.5``, ``c_y' = s_y (c_y + 0.5) - 0.5``. The focal lengths are ``f' = m s_x f`` for both axes
  (square pixels up to the TUM rig's own ``f_y / f_x``, 1.00017 for cam0 and 0.99997 for cam1),
  ``m`` the one factor that gives cam1 the horizontal field of view asked for (1 for the TUM
  lens at its own field of view). The distortion acts on normalised coordinates.
- The horizontal field of view of a camera (:func:`horizontal_fov_deg`) is the angle between
  the rays of the left and right image borders (``u = -0.5`` and ``u = W - 0.5``) on the
  principal point's row, through the camera's own lens model.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import torch

from src.formats.sensor import TUM_RAW_RESOLUTION, CameraCalib, RigCalib
from src.geometry import lens_project, lens_unproject
from src.utils.errors import UserError

__all__ = ["LENSES", "horizontal_fov_deg", "scaled_rig", "tum_rig"]

LENSES = {"equidistant": 4, "radtan": 4}
"""The simulator's lens models and their coefficient counts: ``equidistant`` (OpenCV fisheye
k1..k4, the TUM rig's) and ``radtan`` (pinhole with OpenCV's / ROS ``plumb_bob`` k1, k2, p1, p2;
Kalibr's ``radtan``)."""
_BORDER_STEPS = 129  # the lens is checked on this many points per image axis, borders included

_CAM0_K = [743.4286936207343, 743.5545205462922, 618.7186883884866, 506.7275058699658]
_CAM0_D = [
    0.023584346301328347,
    -0.006764098468377487,
    0.010259071387776937,
    -0.0037561745737771414,
]
_CAM1_K = [739.1654756101043, 739.1438452683457, 625.826167006398, 517.3370973594253]
_CAM1_D = [0.019327620961435945, 0.006784242994724914, -0.008658628531456217, 0.0051893686731546585]
_CAM0_T_CAM_IMU = [
    [-0.00596386151962109, -0.9999548067377452, 0.0074038393994521196, 0.05250867995679271],
    [-0.9999628101053462, 0.006009708608102947, 0.006185613038727172, 0.0077584026106338085],
    [-0.006229828408066805, -0.007366673911867888, -0.999953459593736, -0.04241050920541196],
    [0.0, 0.0, 0.0, 1.0],
]
_CAM1_T_CAM_IMU = [
    [-0.0027687291789002095, -0.9999872674970001, 0.004218884048773266, -0.05688384754602901],
    [-0.9999356528558058, 0.002814949729190873, 0.010989367855138411, 0.007618902284014501],
    [-0.011001103879489809, -0.004188185992194848, -0.9999307150055582, -0.042436390295094266],
    [0.0, 0.0, 0.0, 1.0],
]
_T_CN_CNM1 = [
    [0.9999898230675194, -0.0032149094951349666, 0.003165141123167508, -0.10923281531657063],
    [0.0032300187644357624, 0.9999833583589267, -0.0047801656858271774, -0.0005117044964461212],
    [-0.003149720649973306, 0.004790340503623662, 0.9999835658138021, 0.00010164421140626545],
    [0.0, 0.0, 0.0, 1.0],
]


def tum_rig() -> RigCalib:
    """The real TUM-RS calibration at 1280 x 1024 (cam0 global shutter, cam1 rolling shutter)."""
    return RigCalib(
        cam0=CameraCalib(
            intrinsics=np.array(_CAM0_K),
            distortion=np.array(_CAM0_D),
            resolution=TUM_RAW_RESOLUTION,
            T_cam_imu=np.array(_CAM0_T_CAM_IMU),
        ),
        cam1=CameraCalib(
            intrinsics=np.array(_CAM1_K),
            distortion=np.array(_CAM1_D),
            resolution=TUM_RAW_RESOLUTION,
            T_cam_imu=np.array(_CAM1_T_CAM_IMU),
        ),
        T_cn_cnm1=np.array(_T_CN_CNM1),
    )


def horizontal_fov_deg(cam: CameraCalib) -> float:
    """The horizontal field of view of ``cam`` in degrees (module Conventions); NaN when its lens
    has no inverse at the image border."""
    k = torch.as_tensor(np.asarray(cam.intrinsics), dtype=torch.float64)
    D = torch.as_tensor(np.asarray(cam.distortion), dtype=torch.float64)
    cy = float(cam.intrinsics[3])
    uv = torch.tensor([[-0.5, cy], [cam.resolution[0] - 0.5, cy]], dtype=torch.float64)
    a, b = lens_unproject(uv, k, cam.distortion_model, D).unbind(0)
    angle = torch.atan2(torch.linalg.cross(a, b).norm(), (a * b).sum())
    return math.degrees(float(angle))


def _scale_camera(
    cam: CameraCalib, resolution: tuple[int, int], m: float, model: str, D: np.ndarray
) -> CameraCalib:
    sx = resolution[0] / cam.resolution[0]
    sy = resolution[1] / cam.resolution[1]
    fx, fy, cx, cy = cam.intrinsics
    k = np.array([fx * sx * m, fy * sx * m, (cx + 0.5) * sx - 0.5, (cy + 0.5) * sy - 0.5])
    return replace(
        cam,
        intrinsics=k,
        distortion=np.array(D, dtype=np.float64),
        resolution=(int(resolution[0]), int(resolution[1])),
        T_cam_imu=cam.T_cam_imu.copy(),
        distortion_model=model,
    )


def _focal_factor(cam1: CameraCalib, resolution, model: str, D: np.ndarray, fov: float) -> float:
    """The factor ``m`` of cam1's scaled focal length that gives it the horizontal field of view
    ``fov`` (degrees) through lens ``model`` ``D`` (bisection on ``log m``: the field of view
    falls as the focal length grows)."""

    def fov_of(log_m: float) -> float:
        got = horizontal_fov_deg(_scale_camera(cam1, resolution, math.exp(log_m), model, D))
        return math.inf if math.isnan(got) else got  # no inverse: wider than the lens can see

    lo, hi = math.log(1e-3), math.log(1e3)
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if fov_of(mid) > fov:
            lo = mid
        else:
            hi = mid
    m, got = math.exp(hi), fov_of(hi)  # hi: never wider than asked, never without an inverse
    if not abs(got - fov) <= 1e-6:
        raise UserError(
            f"fov_deg={fov:g}: the {model} lens distortion={D.tolist()} sees at most {got:.2f} "
            "degrees across the image's width (beyond that it folds over or has no inverse); "
            "ask for a narrower fov_deg"
        )
    return m


def _check_lens(cam: CameraCalib, name: str) -> None:
    """Every pixel of a grid spanning ``cam``'s image (its borders included) has a ray, and the
    ray projects back onto the pixel (no fold of the lens in the image)."""
    w, h = cam.resolution
    us = torch.linspace(-0.5, w - 0.5, _BORDER_STEPS, dtype=torch.float64)
    vs = torch.linspace(-0.5, h - 0.5, _BORDER_STEPS, dtype=torch.float64)
    uv = torch.stack(torch.meshgrid(us, vs, indexing="xy"), -1).reshape(-1, 2)
    k = torch.as_tensor(cam.intrinsics, dtype=torch.float64)
    D = torch.as_tensor(cam.distortion, dtype=torch.float64)
    ray = lens_unproject(uv, k, cam.distortion_model, D)
    ok = torch.isfinite(ray).all(-1)
    if ok.all():
        back = lens_project(ray, k, cam.distortion_model, D)
        ok = (back - uv).abs().amax(-1) < 1e-6
    if not ok.all():
        bad = uv[~ok][0].tolist()
        raise UserError(
            f"distortion={cam.distortion.tolist()} ({cam.distortion_model}): the lens of {name} "
            f"has no inverse at pixel ({bad[0]:.1f}, {bad[1]:.1f}) of the {w}x{h} image (it "
            "folds over there); use milder coefficients or a narrower fov_deg"
        )


def scaled_rig(
    resolution: tuple[int, int],
    fov_deg: float | None = None,
    distortion_model: str = "equidistant",
    distortion=None,
) -> RigCalib:
    """``tum_rig()`` with both cameras at ``resolution = (W, H)`` (any aspect), cam1's horizontal
    field of view ``fov_deg`` (None: the TUM rig's) and lens ``distortion_model`` with
    coefficients ``distortion`` (None: the TUM rig's own, equidistant only) on both cameras
    (module Conventions). The TUM lens at its own field of view gives exactly the TUM
    intrinsics scaled (``m = 1``): at a 5:4 size, the rig of the 5:4-only simulator.

    Raises:
        UserError: naming ``raw_resolution`` (a size < 2), ``fov_deg`` (not in (0, 180), or
            wider than the lens can see), ``distortion_model`` or ``distortion`` (another model,
            another coefficient count, a lens that folds over inside the image).
    """
    w, h = (int(x) for x in resolution)
    if w < 2 or h < 2:
        raise UserError(f"raw_resolution must be [W, H] with W, H >= 2, got {list(resolution)}")
    if distortion_model not in LENSES:
        raise UserError(f"distortion_model must be one of {list(LENSES)}, got {distortion_model!r}")
    if distortion is None and distortion_model != "equidistant":
        raise UserError(
            f"distortion_model={distortion_model} needs distortion=[k1, k2, p1, p2] (the TUM "
            "rig's coefficients are equidistant ones; [0, 0, 0, 0] is a pinhole without "
            "distortion)"
        )
    n = LENSES[distortion_model]
    if distortion is not None:
        try:
            D = np.asarray(distortion, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            D = np.full(0, np.nan)
        if len(D) != n or not np.isfinite(D).all() or isinstance(distortion, str):
            raise UserError(
                f"distortion must be {n} finite numbers for distortion_model="
                f"{distortion_model}, got {distortion!r}"
            )
    if fov_deg is not None:
        ok = isinstance(fov_deg, int | float) and not isinstance(fov_deg, bool)
        if not (ok and math.isfinite(fov_deg) and 0 < fov_deg < 180):
            raise UserError(f"fov_deg must be degrees in (0, 180) or null, got {fov_deg!r}")
    rig = tum_rig()
    tum_lens = distortion is None
    if (w, h) == TUM_RAW_RESOLUTION and tum_lens and fov_deg is None:
        return rig
    m = 1.0
    if fov_deg is not None or not tum_lens:
        fov = horizontal_fov_deg(rig.cam1) if fov_deg is None else float(fov_deg)
        D1 = rig.cam1.distortion if tum_lens else D
        m = _focal_factor(rig.cam1, (w, h), distortion_model, D1, fov)
    out = RigCalib(
        cam0=_scale_camera(rig.cam0, (w, h), m, distortion_model,
                           rig.cam0.distortion if tum_lens else D),
        cam1=_scale_camera(rig.cam1, (w, h), m, distortion_model,
                           rig.cam1.distortion if tum_lens else D),
        T_cn_cnm1=rig.T_cn_cnm1.copy(),
    )  # fmt: skip
    if not tum_lens or fov_deg is not None:
        for name in ("cam0", "cam1"):
            _check_lens(getattr(out, name), name)
    return out
