"""The simulated rig: the real TUM-RS calibration (``docs/formats.md``), scaled to any size.

Conventions
- ``T_cam_imu`` maps IMU-frame points into the camera frame; ``T_world_cam = T_world_imu @
  inv(T_cam_imu)``.
- Scaling a calibration by ``s = W / 1280`` keeps pixel centres at integer coordinates:
  ``f' = s f``, ``c' = s (c + 0.5) - 0.5``. The distortion (on normalised coordinates) is unchanged.
"""

from __future__ import annotations

import numpy as np

from src.formats.sensor import TUM_RAW_RESOLUTION, CameraCalib, RigCalib
from src.utils.errors import UserError

__all__ = ["scaled_rig", "tum_rig"]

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


def _scale_camera(cam: CameraCalib, resolution: tuple[int, int]) -> CameraCalib:
    s = resolution[0] / cam.resolution[0]
    fx, fy, cx, cy = cam.intrinsics
    k = np.array([fx * s, fy * s, (cx + 0.5) * s - 0.5, (cy + 0.5) * s - 0.5])
    return CameraCalib(
        intrinsics=k,
        distortion=cam.distortion.copy(),
        resolution=(int(resolution[0]), int(resolution[1])),
        T_cam_imu=cam.T_cam_imu.copy(),
    )


def scaled_rig(resolution: tuple[int, int]) -> RigCalib:
    """``tum_rig()`` with both cameras scaled to ``resolution = (W, H)`` (aspect 5:4, checked).

    Raises:
        ValueError: naming ``raw_resolution`` when the aspect is not 1280:1024 or a size is < 2.
    """
    w, h = (int(x) for x in resolution)
    if w < 2 or h < 2:
        raise UserError(f"raw_resolution must be [W, H] with W, H >= 2, got {list(resolution)}")
    if w * TUM_RAW_RESOLUTION[1] != h * TUM_RAW_RESOLUTION[0]:
        raise UserError(
            f"raw_resolution {list(resolution)} does not match the rig's aspect "
            f"{TUM_RAW_RESOLUTION[0]}:{TUM_RAW_RESOLUTION[1]} (5:4); "
            "use e.g. [640, 512] or [320, 256]"
        )
    rig = tum_rig()
    if (w, h) == TUM_RAW_RESOLUTION:
        return rig
    return RigCalib(
        cam0=_scale_camera(rig.cam0, (w, h)),
        cam1=_scale_camera(rig.cam1, (w, h)),
        T_cn_cnm1=rig.T_cn_cnm1.copy(),
    )
