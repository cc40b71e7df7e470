"""Small geometry-consistent processed sequences, made in seconds (tests, benchmarks, smoke runs).

Each frame gets a constant angular velocity ``w`` and linear velocity ``c`` (random per frame); row
``v`` is read at ``t_v = v * readout_s / (H - 1)`` (``readout_s`` from the first to the last row;
the row spacing is recorded in ``cam1/prepare_meta.json`` as ``row_delay_s``) and its pose is
``(c t_v, w t_v)`` (translation, axis-angle), the row IMU is the gyroscope ``w`` and a gravity-like
accelerometer, both with a little noise. Depth is a smooth random field with NaN holes; the flow is
:func:`src.geometry.rs_to_gs_flow` of that depth and those row poses through a LUT that bends the
scan lines like a rectified lens would; the GS1 image is the RS image corrected with that flow
(:func:`src.correction.inverse_warp.correct_image`). Files are written in the processed layout by
its writer (:class:`src.data.prepare.writer.SequenceWriter`, the spec's four per-frame kinds), so
they read back like a prepared set.

Conventions: as the processed-format spec (row pose ``T_v`` maps row v's camera frame into row 0's).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import torch

from src.correction.inverse_warp import correct_image
from src.data.prepare.writer import SequenceWriter
from src.formats.processed import SPEC_FRAME_KINDS
from src.formats.sensor import row_delay_from_readout, row_time_s
from src.geometry import rs_to_gs_flow

__all__ = ["synthetic_lut", "write_synthetic_processed"]


def synthetic_lut(height: int, width: int, bend: float = 2.0) -> np.ndarray:
    """A lens-like scan-line LUT ``(H, W)`` int64 (rows bend by up to ``bend`` at the corners)."""
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    cu, cv = (width - 1) / 2, (height - 1) / 2
    lut = v + bend * ((u - cu) / max(cu, 1)) ** 2 * ((v - cv) / max(cv, 1))
    return np.clip(np.rint(lut), 0, height - 1).astype(np.int64)


def _smooth_field(rng: np.random.Generator, height: int, width: int, cells: int = 4) -> np.ndarray:
    """Random field in [0, 1] varying over about ``cells`` cells per side: ``(H, W)`` float64."""
    coarse = rng.random((cells + 1, cells + 1))
    return cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC).clip(0, 1)


def write_synthetic_processed(
    root: str | Path,
    seqs: Sequence[int] = (1, 2, 7),
    n_frames: int = 8,
    size: tuple[int, int] = (64, 64),
    seed: int = 0,
    omega_std: float = 1.0,
    velocity_std: float = 0.3,
    readout_s: float = 0.030,
    nan_fraction: float = 0.05,
) -> dict[int, Path]:
    """Write synthetic sequences ``root/seqNN`` in the processed layout.

    Args:
        root: the processed folder to write.
        seqs: sequence numbers.
        n_frames: frames per sequence.
        size: (W, H) of the images.
        seed: random seed (the same seed writes the same files).
        omega_std, velocity_std: per-axis standard deviation of the angular (rad/s) and linear
            (m/s) velocity of each frame.
        readout_s: time from the first to the last row.
        nan_fraction: share of pixels with unknown depth (and so flow).

    Returns:
        ``{seq id: sequence folder}``.
    """
    width, height = size
    rng = np.random.default_rng(seed)
    fx = fy = 0.8 * width
    k = np.array([fx, fy, (width - 1) / 2, (height - 1) / 2])
    lut = synthetic_lut(height, width)
    row_delay_s = row_delay_from_readout(readout_s, height)
    t_rows = row_time_s(0.0, np.arange(height), row_delay_s)
    out: dict[int, Path] = {}
    for seq in seqs:
        writer = SequenceWriter(root, seq, kinds=SPEC_FRAME_KINDS)
        writer.prepare_folders()
        omega = rng.normal(0, omega_std, (n_frames, 3))
        vel = rng.normal(0, velocity_std, (n_frames, 3))
        poses = np.concatenate(
            [vel[:, None] * t_rows[None, :, None], omega[:, None] * t_rows[None, :, None]], -1
        )
        gyro = omega[:, None] + rng.normal(0, 0.01, (n_frames, height, 3))
        acc = np.array([0.0, 9.81, 0.0]) + rng.normal(0, 0.05, (n_frames, height, 3))
        writer.write_meta({"source": "synthetic", "seed": seed, "row_delay_s": row_delay_s})
        world = np.tile([0.0, 0, 0, 0, 0, 0, 1], (n_frames, 1))  # T_world_cam1 = identity
        writer.write_sequence(np.array([*k, -0.05]), lut, np.arange(n_frames), world)
        writer.write_rows("row_poses", poses)
        writer.write_rows("row_imu", np.concatenate([gyro, acc], -1))
        depth = np.stack([1.0 + 3.0 * _smooth_field(rng, height, width) for _ in range(n_frames)])
        depth[rng.random(depth.shape) < nan_fraction] = np.nan
        k_t = torch.from_numpy(np.tile(k, (n_frames, 1)))
        flow = rs_to_gs_flow(
            torch.from_numpy(depth), torch.from_numpy(poses), k_t, torch.from_numpy(lut)
        )
        images = np.stack(
            [
                (255 * _smooth_field(rng, height, width, cells=12)).astype(np.uint8)
                for _ in range(n_frames)
            ]
        )
        gs = correct_image(torch.from_numpy(images), flow).numpy()
        for i in range(n_frames):
            writer.write_frame(i, images[i], gs[i], depth[i], flow[i].numpy())
        out[int(seq)] = writer.seq_dir
    return out
