"""WHU-style sequences (``src.data.whu``) converted to the processed layout.

A WHU-style sequence has one rolling-shutter camera with global-shutter images of the same instants
(``gs_instant: first_row``: exactly the GS1 image of the processed layout), IMU samples and
ground-truth poses. :func:`convert_whu_sequence` writes it as a processed sequence
(``docs/formats.md``) at the networks' image size, so that the test-only DataModule
(``data=whu``, :class:`src.data.datamodules.WhuDataModule`) and the evaluation pipeline
(``python -m src.eval experiment=generalization_whu``) read it like any processed sequence:

- images: the raw RS and GS images resized and undistorted (equidistant fisheye -> pinhole,
  ``cv2.fisheye``) with the same resize + remap as ``src.data.rectify``; the pinhole
  camera is ``cv2.fisheye.estimateNewCameraMatrixForUndistortRectify`` (``balance``);
- scan-line LUT: raw row of each undistorted pixel in processed-row units (the prepare step's
  rule); row times ``t_frame + v * processed_row_delay_s(row_delay, H_raw, H)``;
- row IMU: ``src.data.row_imu`` (rotated into the camera frame with ``T_cam_imu``);
- row poses: the ground-truth poses through ``src.data.row_poses`` (``PoseSpline``);
- depth and flow: the simulator's exact truth (``src.sim.truth.truth_frame``) where the
  sequence has one (``sim/``), else NaN (unknown): then only image metrics exist;
- ``flows_rs2gs_cv``: the constant-velocity variant of that flow (the same depth projected with
  the constant-velocity row poses, ``src.data.prepare.gs_flow.constant_velocity_flow``, as the
  prepare step makes it), NaN where the depth is unknown.

Frames whose readout the IMU or the ground truth does not cover (gaps included, as in
``src.prepare``) are left out. The settings and
the processed row delay are recorded in ``cam1/prepare_meta.json`` (the evaluation reads the row
delay there); a folder converted with other settings is refused, never mixed.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from src.data.prepare.gs_flow import constant_velocity_flow
from src.data.prepare.writer import SequenceWriter
from src.data.processed import ProcessedSequence, open_processed_sequence
from src.data.rectify import remap_raw
from src.data.row_imu import row_imu
from src.data.row_poses import PoseSpline, readout_drops, row_poses, row_times_s
from src.data.undistort import default_intrinsics, undistort_maps
from src.data.whu import read_sequence
from src.formats.processed import check_size
from src.formats.sensor import CameraCalib, processed_row_delay_s
from src.geometry import intrinsics_to_matrix, matrix_to_quaternion_xyzw
from src.utils.errors import InputNotFoundError, UserError

log = logging.getLogger(__name__)

__all__ = ["MonoRectification", "build_mono_rectification", "convert_whu_sequence"]


@dataclass(frozen=True)
class MonoRectification:
    """Undistortion of one fisheye camera to a pinhole camera of ``size`` (W, H).

    Attributes mirror ``src.data.rectify.StereoRectification`` for the one camera (named
    cam1 as the network's camera), so the simulator's truth helpers accept it
    (:class:`src.sim.truth.RectifiedCam1`):
    ``R_rect_cam1`` is the identity, ``raw_row_cam1`` the exact raw row of each output pixel.
    """

    size: tuple[int, int]
    raw_size: tuple[int, int]
    K: np.ndarray
    R_rect_cam1: np.ndarray
    map_cam1: np.ndarray
    lut: np.ndarray
    raw_row_cam1: np.ndarray

    @property
    def intrinsics(self) -> np.ndarray:
        """``(4,)`` fx, fy, cx, cy of the pinhole camera."""
        return np.array([self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]])

    def rectify(self, image: np.ndarray, cam: int = 1) -> np.ndarray:
        """Resize a raw image to ``size`` and undistort it (0 outside the raw view)."""
        return remap_raw(image, self.raw_size, self.size, self.map_cam1)


def build_mono_rectification(
    cam: CameraCalib, size: tuple[int, int], balance: float = 0.0
) -> MonoRectification:
    """Pinhole undistortion of an equidistant camera at ``size`` (W, H)."""
    if cam.distortion_model != "equidistant":
        raise UserError(
            f"WHU camera: distortion_model must be equidistant, got {cam.distortion_model!r}"
        )
    w, h = (int(size[0]), int(size[1]))
    k_out = default_intrinsics(cam, (w, h), balance)
    maps, _, raw_row, lut = undistort_maps(cam, (w, h), k_out)
    return MonoRectification(
        size=(w, h),
        raw_size=(int(cam.resolution[0]), int(cam.resolution[1])),
        K=intrinsics_to_matrix(torch.from_numpy(k_out)).numpy(),
        R_rect_cam1=np.eye(3),
        map_cam1=maps,
        lut=lut,
        raw_row_cam1=raw_row,
    )


def convert_whu_sequence(
    seq_dir: str | Path,
    out_root: str | Path,
    seq_id: int,
    size: tuple[int, int],
    layout=None,
    balance: float = 0.0,
    max_frames: int | None = None,
    max_imu_gap_s: float = 0.05,
    max_gt_gap_s: float = 0.05,
) -> ProcessedSequence:
    """Write one WHU-style sequence as processed sequence ``out_root/seqNN`` (resumable).

    Args:
        seq_dir: the WHU-style sequence folder.
        out_root: the processed root to write.
        seq_id: the processed sequence number.
        size: (W, H) of the output (the networks' image size: multiples of 32).
        layout: the WHU layout (``src.data.whu.read_sequence``'s argument).
        balance: ``cv2.fisheye`` balance of the pinhole camera (0 = valid pixels only).
        max_frames: keep at most this many (covered) frames, evenly spread; None = all.
        max_imu_gap_s, max_gt_gap_s: a frame whose readout overlaps a longer gap between IMU /
            ground-truth samples is left out (the rule of ``src.prepare``,
            :func:`src.data.row_poses.readout_drops`).

    Returns:
        The opened processed sequence.

    Raises:
        ValueError: ``out_root/seqNN`` was converted with other settings (naming them).
    """
    from src.sim.truth import SimTruth, truth_frame

    size = check_size(size, "size")
    seq = read_sequence(seq_dir, layout)
    rect = build_mono_rectification(seq.camera, size, balance)
    w, h = rect.size
    dt = processed_row_delay_s(seq.row_delay_s, rect.raw_size[1], h)
    ref = int(seq.frame_ns[0])
    sensors = {"IMU": (seq.imu_ns, max_imu_gap_s), "ground truth": (seq.gt_ns, max_gt_gap_s)}
    reasons = readout_drops(seq.frame_ns, h, dt, ref, sensors)
    kept = np.array([j for j, r in enumerate(reasons) if r is None], dtype=np.int64)
    if max_frames is not None and len(kept) > max_frames:
        kept = kept[np.unique(np.linspace(0, len(kept) - 1, max_frames).round().astype(int))]
    if len(kept) == 0:
        raise UserError(f"{seq_dir}: no frame whose readout the IMU and ground truth cover")
    times = row_times_s(seq.frame_ns[kept], h, dt, ref)
    spline = PoseSpline.fit(seq.gt_ns, seq.gt_t, seq.gt_q_wxyz, ref)
    T_cam_imu = np.asarray(seq.camera.T_cam_imu, dtype=np.float64)
    T_imu_cam = np.linalg.inv(T_cam_imu)
    if seq.layout.gt_pose == "T_world_cam":
        T_imu_cam = np.eye(4)  # the ground truth is the camera's pose already
    poses, t_w_c0 = row_poses(spline, times, T_imu_cam)
    imu = row_imu((seq.imu_ns - ref) * 1e-9, seq.gyro, seq.acc, T_cam_imu[:3, :3], times)
    writer = SequenceWriter(out_root, seq_id)
    writer.prepare_folders()
    writer.check_meta(
        {
            "source": "whu",
            "seq_dir": str(Path(seq_dir).resolve()),
            "layout": dataclasses.asdict(seq.layout),
            "resolution": [w, h],
            "balance": float(balance),
            "max_frames": max_frames,
            "max_imu_gap_s": float(max_imu_gap_s),
            "max_gt_gap_s": float(max_gt_gap_s),
            "row_delay_s": dt,
            "raw": {"row_delay_s": seq.row_delay_s, "resolution": list(rect.raw_size)},
        }
    )
    for role, arr in (("row_poses", poses), ("row_imu", imu)):
        out = writer.open_rows(role, len(kept), h)
        out[:] = arr
        writer.commit_rows(role, out)
    world = np.concatenate(
        [t_w_c0[:, :3, 3], matrix_to_quaternion_xyzw(torch.from_numpy(t_w_c0[:, :3, :3])).numpy()],
        axis=1,
    )
    writer.write_sequence(np.append(rect.intrinsics, 0.0), rect.lut, kept, world)
    try:
        truth = SimTruth.load(seq_dir)
    except FileNotFoundError:
        truth = None
        log.info(f"{seq_dir}: no simulator truth: depth and flow unknown (image metrics only)")
    k_rect = torch.from_numpy(rect.intrinsics)[None]
    lut = torch.from_numpy(rect.lut)
    nan_depth = np.full((h, w), np.nan, np.float32)
    nan_flow = np.full((h, w, 2), np.nan, np.float32)
    for i, j in enumerate(kept):
        if writer.frame_done(i):
            continue
        rs = cv2.imread(str(seq.rs_images[j]), cv2.IMREAD_GRAYSCALE)
        gs = cv2.imread(str(seq.gs_images[j]), cv2.IMREAD_GRAYSCALE)
        if rs is None or gs is None:
            raise InputNotFoundError(f"{seq.rs_images[j]} / {seq.gs_images[j]}: unreadable image")
        if truth is not None:
            depth, flow = truth_frame(truth, rect, int(seq.frame_ns[j]))
            # the constant-velocity variant (the paper's gt_cv) of the same depth, as prepare's
            flow_cv = constant_velocity_flow(
                torch.from_numpy(depth)[None],
                torch.from_numpy(np.asarray(poses[i], dtype=np.float64))[None],
                k_rect,
                lut,
            )[0].numpy()
            depth, flow = depth.astype(np.float32), flow.astype(np.float32)
            flow_cv = flow_cv.astype(np.float32)
        else:
            depth, flow, flow_cv = nan_depth, nan_flow, nan_flow
        writer.write_frame(i, rect.rectify(rs), rect.rectify(gs), depth, flow, flow_cv)
    return open_processed_sequence(writer.seq_dir)
