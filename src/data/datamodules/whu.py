"""Test-only DataModule on WHU-style RS visual-inertial sequences (``data=whu``).

The paper tests its TUM-trained network on the WHU RS-VI dataset without fine-tuning (§4.4). A
WHU-style sequence (read by :func:`src.data.whu.read_sequence` with the ``layout:`` of
``conf/data/whu.yaml``) holds RS and GS images of the same instants, IMU samples, ground-truth
poses and the calibration, but no depth. Each sequence is turned once into the network's input at
``size`` and cached (``<cache_dir>/whu_<W>x<H>/seqNN.npz``, written atomically):

- RS and GS images resized to ``size`` and undistorted (equidistant fisheye -> pinhole with the
  raw intrinsics scaled to ``size``, :func:`src.data.prepare.rectify.scale_intrinsics`);
- the scan-line LUT of each undistorted pixel in processed-row units (the prepare step's formula);
- the row IMU rotated into the camera frame (:func:`src.data.prepare.row_imu.row_imu`) and the
  ground-truth row poses (:class:`src.data.prepare.row_poses.PoseSpline`), at every processed
  row's time; frames whose readout the IMU or the ground truth does not cover are dropped.

Samples have the keys of :class:`src.data.datamodules.ProcessedFrames`; ``depth`` and ``flow``
are zero with all-False masks (no depth in WHU), so the EPE metrics are undefined there and a pose
model reports ``test/pose_loss``; ``image_gs`` holds the GS image for viewing.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import lightning as L
import numpy as np
import torch
from omegaconf import OmegaConf
from torch.utils.data import DataLoader, Dataset

from src.data.prepare.images import read_gray
from src.data.prepare.rectify import scale_intrinsics
from src.data.prepare.row_imu import row_imu
from src.data.prepare.row_poses import (
    PoseSpline,
    coverage_drops,
    processed_row_delay_s,
    row_poses,
    row_times_s,
)
from src.data.whu import find_sequences, read_sequence
from src.data.whu.layout import load_layout
from src.models.components.rsposenet import SENSOR_CHANNELS

log = logging.getLogger(__name__)

__all__ = ["WhuDataModule", "WhuFrames", "whu_network_inputs"]

CACHE_VERSION = 1


def _undistort_maps(calib, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """cv2.remap maps ``(H, W)`` x2 into the resized raw image, and the pinhole intrinsics (4,)."""
    raw_size = tuple(int(x) for x in calib.resolution)
    k = scale_intrinsics(calib.intrinsics, raw_size, size)
    kmat = np.array([[k[0], 0.0, k[2]], [0.0, k[1], k[3]], [0.0, 0.0, 1.0]])
    dist = np.asarray(calib.distortion, dtype=np.float64).reshape(4, 1)
    mx, my = cv2.fisheye.initUndistortRectifyMap(kmat, dist, np.eye(3), kmat, size, cv2.CV_32FC1)
    return mx, my, k


def whu_network_inputs(
    seq_dir: str | Path, layout: Any, size: tuple[int, int], smoothing: str | float | None = "gcv"
) -> dict[str, np.ndarray]:
    """Everything the networks need from one WHU-style sequence, at ``size`` (W, H).

    Returns:
        ``images``, ``images_gs`` ``(n, H, W)`` uint8; ``row_imu``, ``row_poses`` ``(n, H, 6)``;
        ``lut`` ``(H, W)`` int64; ``intrinsics`` ``(4,)``; ``frames`` ``(n,)`` raw frame indices.
    """
    seq = read_sequence(seq_dir, layout)
    w, h = (int(x) for x in size)
    w_raw, h_raw = (int(x) for x in seq.camera.resolution)
    mx, my, k = _undistort_maps(seq.camera, (w, h))
    raw_row = (my.astype(np.float64) + 0.5) * (h_raw / h) - 0.5
    lut = np.clip(np.rint(raw_row * (h - 1) / (h_raw - 1)), 0, h - 1).astype(np.int64)

    ref = int(seq.frame_ns[0])
    dt = processed_row_delay_s(seq.row_delay_s, h_raw, h)
    times = row_times_s(seq.frame_ns, h, dt, ref)
    reasons = [
        a or b
        for a, b in zip(
            coverage_drops(
                times[:, 0], times[:, -1], (seq.gt_ns - ref) * 1e-9, 0.05, "ground truth"
            ),
            coverage_drops(times[:, 0], times[:, -1], (seq.imu_ns - ref) * 1e-9, 0.05, "IMU"),
            strict=True,
        )
    ]
    kept = np.array([i for i, r in enumerate(reasons) if r is None], dtype=np.int64)
    if len(kept) == 0:
        raise ValueError(f"{seq.root}: no frame whose readout the IMU and ground truth cover")
    times = times[kept]
    t_cam_imu = np.asarray(seq.camera.T_cam_imu, dtype=np.float64)
    imu = row_imu((seq.imu_ns - ref) * 1e-9, seq.gyro, seq.acc, t_cam_imu[:3, :3], times)
    spline = PoseSpline.fit(seq.gt_ns, seq.gt_t, seq.gt_q_wxyz, ref, smoothing=smoothing)
    t_gt_cam = np.linalg.inv(t_cam_imu) if seq.layout.gt_pose == "T_world_imu" else np.eye(4)
    poses, _ = row_poses(spline, times, t_gt_cam)

    def undistort(path: Path) -> np.ndarray:
        img = read_gray(path, (w_raw, h_raw))
        if (w, h) != (w_raw, h_raw):
            shrink = w < w_raw and h < h_raw
            img = cv2.resize(
                img, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
            )
        return cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)

    return {
        "images": np.stack([undistort(seq.rs_images[i]) for i in kept]),
        "images_gs": np.stack([undistort(seq.gs_images[i]) for i in kept]),
        "row_imu": imu.astype(np.float32),
        "row_poses": poses.astype(np.float32),
        "lut": lut,
        "intrinsics": k,
        "frames": kept,
    }


class WhuFrames(Dataset):
    """Samples of cached WHU sequences (keys of :class:`ProcessedFrames`, no depth or flow).

    Args:
        arrays: per sequence id, the :func:`whu_network_inputs` arrays.
        sensors: IMU channels to serve.
    """

    def __init__(
        self, arrays: Mapping[int, Mapping[str, np.ndarray]], sensors: str = "full"
    ) -> None:
        if sensors not in SENSOR_CHANNELS:
            raise ValueError(f"sensors must be one of {list(SENSOR_CHANNELS)}, got {sensors!r}")
        channels = list(SENSOR_CHANNELS[sensors])
        self.seq_ids = list(arrays)
        self.arrays = [dict(arrays[s]) for s in self.seq_ids]
        for a in self.arrays:
            a["imu"] = torch.from_numpy(np.ascontiguousarray(a["row_imu"][..., channels]))
        self.index = [(k, i) for k, a in enumerate(self.arrays) for i in range(len(a["frames"]))]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        k, f = self.index[i]
        a = self.arrays[k]
        h, w = a["lut"].shape
        return {
            "image": torch.from_numpy(a["images"][f]).float().div_(255.0)[None],
            "image_gs": torch.from_numpy(a["images_gs"][f]).float().div_(255.0)[None],
            "imu": a["imu"][f],
            "row_poses": torch.from_numpy(a["row_poses"][f]),
            "depth": torch.zeros(h, w),
            "depth_mask": torch.zeros(h, w, dtype=torch.bool),
            "flow": torch.zeros(h, w, 2),
            "flow_mask": torch.zeros(h, w, dtype=torch.bool),
            "intrinsics": torch.from_numpy(a["intrinsics"].astype(np.float32)),
            "lut": torch.from_numpy(a["lut"].astype(np.int16)),
            "seq_id": torch.tensor(self.seq_ids[k]),
            "frame": torch.tensor(int(a["frames"][f])),
        }


class WhuDataModule(L.LightningDataModule):
    """Test-only DataModule on a WHU-style dataset root.

    Args:
        root: the dataset root (sequence folders named by ``layout.seq_dir``).
        layout: the ``layout:`` mapping of ``conf/data/whu.yaml`` (None = that file's).
        size: network input (W, H) (the trained model's: 320 x 256 paper, 160 x 128 quick start).
        sensors: IMU channels (follows ``model.sensors``).
        seqs: sequences to test; None = every one found.
        batch_size, num_workers: of the test DataLoader.
        cache_dir: where the per-sequence caches go; None = ``<root>/cache``.
        smoothing: ground-truth pose smoothing (:meth:`PoseSpline.fit`).
    """

    def __init__(
        self,
        root: str | os.PathLike,
        layout: Mapping[str, Any] | None = None,
        size: Sequence[int] = (320, 256),
        sensors: str = "full",
        seqs: Sequence[int] | None = None,
        batch_size: int = 8,
        num_workers: int = 2,
        cache_dir: str | os.PathLike | None = None,
        smoothing: str | float | None = "gcv",
    ) -> None:
        super().__init__()
        layout = OmegaConf.to_container(layout) if OmegaConf.is_config(layout) else layout
        root, size = str(root), [int(x) for x in size]
        seqs = None if seqs is None else [int(s) for s in seqs]
        cache_dir = None if cache_dir is None else str(cache_dir)
        if sensors not in SENSOR_CHANNELS:
            raise ValueError(
                f"data.sensors must be one of {list(SENSOR_CHANNELS)}, got {sensors!r}"
            )
        self.save_hyperparameters(logger=False)
        self.root = Path(root)
        self.layout = load_layout(layout)
        self.test_set: WhuFrames | None = None

    def _sequences(self) -> dict[int, Path]:
        if not self.root.is_dir():
            raise FileNotFoundError(
                f"{self.root}: WHU dataset root does not exist (a simulated one: "
                f"python -m src.simulate format=whu out_dir={self.root})"
            )
        found = find_sequences(self.root, self.layout)
        wanted = self.hparams.seqs or list(found)
        missing = [s for s in wanted if s not in found]
        if not found or missing:
            pattern = self.layout.seq_dir
            raise FileNotFoundError(
                f"{self.root}: sequences {missing or 'none'} missing (folders {pattern!r})"
            )
        return {s: found[s] for s in wanted}

    def _cache_path(self, seq: int) -> Path:
        w, h = self.hparams.size
        base = Path(self.hparams.cache_dir) if self.hparams.cache_dir else self.root / "cache"
        return base / f"whu_{w}x{h}" / f"seq{seq:02d}.npz"

    def _signature(self, seq_dir: Path) -> str:
        files = sorted(p for p in seq_dir.rglob("*") if p.is_file())
        stats = [
            (str(p.relative_to(seq_dir)), p.stat().st_size, p.stat().st_mtime_ns) for p in files
        ]
        return json.dumps([CACHE_VERSION, self.hparams.size, str(self.hparams.smoothing), stats])

    def prepare_data(self) -> None:
        """Build the missing or stale per-sequence caches (rank zero only)."""
        for seq, seq_dir in self._sequences().items():
            path = self._cache_path(seq)
            signature = self._signature(seq_dir)
            if path.is_file():
                with np.load(path) as old:
                    if str(old["signature"]) == signature:
                        continue
            arrays = whu_network_inputs(
                seq_dir, self.layout, tuple(self.hparams.size), self.hparams.smoothing
            )
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.npz")
            np.savez(tmp, signature=np.array(signature), **arrays)
            os.replace(tmp, path)
            log.info(f"{seq_dir}: {len(arrays['frames'])} frames cached in {path}")

    def setup(self, stage: str | None = None) -> None:
        if stage in ("fit", "validate"):
            raise ValueError(
                "data=whu is a test-only module (the paper tests TUM-trained networks on WHU): "
                "use it with python -m src.eval ckpt_path=<checkpoint> data=whu"
            )
        if self.test_set is not None:
            return
        arrays = {}
        for seq in self._sequences():
            path = self._cache_path(seq)
            if not path.is_file():
                raise FileNotFoundError(f"{path}: cache missing (prepare_data builds it)")
            with np.load(path) as data:
                arrays[seq] = {k: data[k] for k in data.files if k != "signature"}
        self.test_set = WhuFrames(arrays, sensors=self.hparams.sensors)

    def test_dataloader(self) -> DataLoader:
        sampler = None
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            from lightning.pytorch.overrides.distributed import UnrepeatedDistributedSampler

            sampler = UnrepeatedDistributedSampler(self.test_set, shuffle=False)
        workers = int(self.hparams.num_workers)
        return DataLoader(
            self.test_set,
            batch_size=int(self.hparams.batch_size),
            shuffle=False,
            sampler=sampler,
            num_workers=workers,
            persistent_workers=workers > 0,
        )
