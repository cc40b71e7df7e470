"""``method=gyro`` at full resolution: the integrated gyroscope turned into one remap per frame.

The gyroscope (rotated into the camera by ``T_cam_imu``, camera-IMU time shift applied) is
interpolated to every output row's capture time (``src.data.row_imu``) and integrated
from row 0 (``src.geometry.imu.gyro_row_rotation_matrices``, the integration of the gyro reference
and the networks' gyro prior), re-referenced to the reference row (``R'_v = R_ref^T R_v``), and
``src.correction.rotation_remap`` solves, for every global-shutter pixel of the output camera,
where it reads the raw image (the row fixed point, the lens included): the corrected frame is one
``cv2.remap`` of the raw image (resized to the output size first when the sizes differ, as the
undistortion does), with no undistorted intermediate image and no forward flow to invert.

It gives the frames of the forward path (``rotation_only_flow`` + ``src.correction.correct_image``
on the undistorted image) within a few hundredths of a pixel (``tests/test_gyro_remap.py``), at a
fraction of its cost (``python -m src.bench target=correct``).
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext

import numpy as np
import torch

from src.correction import correct_image
from src.correction.rotation_remap import RotationRemap, SourceCamera
from src.data.rectify import resize_raw, scale_intrinsics
from src.data.row_imu import row_imu
from src.data.undistort import Undistortion
from src.formats.recording import Recording
from src.formats.sensor import row_time_s
from src.geometry import matrix_to_axis_angle, rotation_only_flow
from src.geometry.imu import gyro_row_rotation_matrices

__all__ = ["GyroRemap", "camera_imu", "default_step", "source_camera"]


def camera_imu(rec: Recording, ref_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The recording's IMU on the camera's clock and in the camera frame: ``(imu_s (M,)`` seconds
    since ``ref_ns`` with the camera-IMU time shift applied, ``gyro (M, 3)``, ``acc (M, 3))``
    rotated by ``T_cam_imu``."""
    cam = rec.camera
    R = np.asarray(cam.T_cam_imu, dtype=np.float64)[:3, :3]
    imu_s = (rec.imu.ns - int(ref_ns)).astype(np.float64) * 1e-9 - cam.timeshift_cam_imu_s
    return imu_s, rec.imu.gyro @ R.T, rec.imu.acc @ R.T


def source_camera(undist: Undistortion) -> SourceCamera:
    """The camera of the raw image resized to ``undist``'s output size (the image the corrected
    frame reads)."""
    cam = undist.camera
    k = scale_intrinsics(cam.intrinsics, cam.resolution, undist.size)
    return SourceCamera(
        model=cam.distortion_model,
        intrinsics=tuple(float(x) for x in k),
        distortion=tuple(float(x) for x in cam.distortion),
        height=int(undist.size[1]),
        raw_height=int(cam.resolution[1]),
    )


def default_step(size: tuple[int, int]) -> int:
    """Node spacing of the map, growing with the image (the lens and the motion are the same
    field of view over more pixels): 8 px below 320 pixels on the long side, 16 px below 1280,
    else 32 px. On the simulator's fisheye the bilinear nodes stay within about 0.01 px of the
    per-pixel solution (640 x 512 at 16 px: 0.011 px at most; 1920 x 1080 at 32 px: 0.014 px
    under a 1.9 rad/s rotation; ``tests/test_gyro_remap.py``)."""
    long_side = max(size)
    return 8 if long_side < 320 else 16 if long_side < 1280 else 32


class GyroRemap:
    """The gyro correction of one recording into one output camera.

    Args:
        rec: the recording (IMU and ``T_cam_imu`` present: checked by the caller).
        undist: the output camera (its ``size``, ``intrinsics`` and ``row_delay_s``).
        ref_ns: the clock origin of the row times (``FramePlan.ref_ns``).
        ref_index: the reference row (``FramePlan.ref_index``).
        iters: fixed-point iterations on the row coordinate.
        step: node spacing (None: :func:`default_step`).
    """

    def __init__(
        self,
        rec: Recording,
        undist: Undistortion,
        ref_ns: int,
        ref_index: int,
        iters: int = 4,
        step: int | None = None,
    ) -> None:
        cam = rec.camera
        self.undist = undist
        self.raw_size = tuple(cam.resolution)
        self.ref_index = int(ref_index)
        self.row_delay_s = float(undist.row_delay_s)
        h = undist.size[1]
        direction = cam.readout_direction
        # each output row's capture time after raw row 0's (negative bottom-to-top, where row 0
        # is read last), and the row the integration starts from: the first one read
        rows = row_time_s(0.0, np.arange(h, dtype=np.float64), self.row_delay_s, direction, h)
        self.rows = rows - rows[0]
        self.bottom_to_top = direction == "bottom_to_top"
        # rotated into the camera once (row_imu then applies the identity)
        self.imu_s, self.gyro, self.acc = camera_imu(rec, ref_ns)
        self.remap = RotationRemap(
            undist.size,
            undist.intrinsics,
            source_camera(undist),
            step=default_step(undist.size) if step is None else int(step),
            iters=int(iters),
        )

    def row_imu(self, row0_s: np.ndarray) -> torch.Tensor:
        """``(B,)`` capture times of raw row 0 -> ``(B, H, 6)`` float64 row IMU in the camera."""
        times = np.asarray(row0_s, dtype=np.float64)[:, None] + self.rows[None, :]
        imu = row_imu(self.imu_s, self.gyro, self.acc, np.eye(3), times)
        return torch.from_numpy(imu)

    def rotations(self, imu: torch.Tensor) -> torch.Tensor:
        """``(B, H, 6)`` row IMU -> ``(B, H, 3, 3)`` float64 row rotations relative to the
        reference row (row frame -> reference frame)."""
        g = imu[..., :3].double()
        if self.bottom_to_top:  # integrated in capture order, from the last row
            rot = gyro_row_rotation_matrices(g.flip(1), self.row_delay_s).flip(1)
            origin = g.shape[1] - 1
        else:
            rot, origin = gyro_row_rotation_matrices(g, self.row_delay_s), 0
        if self.ref_index != origin:
            ref = rot[:, self.ref_index : self.ref_index + 1]
            rot = ref.transpose(-1, -2) @ rot
        return rot

    def source(self, raw: np.ndarray) -> np.ndarray:
        """The raw image resized to the output size (the image the map reads)."""
        return resize_raw(raw, self.raw_size, self.undist.size)

    def flow(self, rot: torch.Tensor) -> torch.Tensor:
        """The forward RS -> GS flow of the same rotations (``src.geometry.rotation_only_flow``
        on the undistorted image's scan-line LUT, float32), ``(B, H, W, 2)``, for callbacks that
        score it."""
        k = torch.as_tensor(self.undist.intrinsics, dtype=torch.float32).expand(len(rot), 4)
        lut = torch.from_numpy(self.undist.lut)
        return rotation_only_flow(matrix_to_axis_angle(rot).float(), k, lut)

    def forward_correct(self, raws: list[np.ndarray], rot: torch.Tensor, iters: int) -> np.ndarray:
        """The forward path this module replaces, for comparisons (tests, ``python -m src.bench
        target=correct``): the undistorted image warped by the inverse of :meth:`flow`
        (``src.correction.correct_image``). ``(B, H, W)`` uint8."""
        rs = torch.from_numpy(np.stack([self.undist.apply(r) for r in raws]))
        return correct_image(rs, self.flow(rot), iters=int(iters)).numpy()

    def __call__(self, sources: list[np.ndarray], rot: torch.Tensor) -> list[np.ndarray]:
        """The corrected frames of ``sources`` (:meth:`source` of each raw image) and their
        ``(B, H, 3, 3)`` rotations."""
        return self.remap(sources, rot)

    def correct_batch(
        self,
        raws: list[np.ndarray],
        row0_s: np.ndarray,
        timer: Callable[[str, int], AbstractContextManager] | None = None,
        rs: bool = False,
        flow: bool = False,
    ) -> tuple[list[np.ndarray], list[np.ndarray] | None, np.ndarray | None]:
        """Correct raw frames whose raw row 0 is read at ``row0_s`` (seconds since ``ref_ns``).

        Args:
            raws: ``(H_raw, W_raw)`` uint8 raw images.
            row0_s: ``(B,)`` their raw row 0's capture times.
            timer: ``timer(stage, frames)`` context manager of the stages ``imu`` (row IMU and
                rotations), ``projection`` (the fixed point at the nodes), ``correction`` (resize,
                upsampled map, remap), ``undistort`` (``rs``) and ``flow``; None = untimed.
            rs: also return the undistorted RS inputs (for a video of input | output).
            flow: also return the forward flows (:meth:`flow`, for scoring).

        Returns:
            ``(corrected, rs images or None, (B, H, W, 2) flows or None)``.
        """

        def stage(name: str, n: int) -> AbstractContextManager:
            return nullcontext() if timer is None else timer(name, n)

        b = len(raws)
        with stage("imu", b):
            rot = self.rotations(self.row_imu(row0_s))
        with stage("projection", b):
            nodes = self.remap.node_maps(rot)
        with stage("correction", b):
            corrected = [
                self.remap.remap(self.source(r), n) for r, n in zip(raws, nodes, strict=True)
            ]
        inputs = None
        if rs:
            with stage("undistort", b):
                inputs = [self.undist.apply(r) for r in raws]
        flows = None
        if flow:
            with stage("flow", b):
                flows = self.flow(rot).numpy()
        return corrected, inputs, flows
