"""A synthetic rolling-shutter recording with tracks made exactly (no rendering): a rotating
pinhole camera, its gyroscope (bias, noise, axis order), and the pixel of every tracked point in
two frames at its own row's time, for tests of the estimation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from src.calibration.tracks import Tracks
from src.formats.recording import ImuSamples, Recording, RsCamera
from src.geometry.orientation import orientations_at, sample_orientations

W, H, F = 320, 256, 200.0


def rates(t: np.ndarray, seed: int) -> np.ndarray:
    """Smooth body rates (rad/s) in the IMU frame: sums of sinusoids of about 2 rad/s."""
    rng = np.random.default_rng([seed, 7])
    out = np.zeros((len(t), 3))
    for axis in range(3):
        for _ in range(3):
            f, a, ph = rng.uniform(0.6, 2.2), rng.uniform(0.5, 1.3), rng.uniform(0, 2 * np.pi)
            out[:, axis] += a * np.sin(2 * np.pi * f * t + ph)
    return out


def make(
    tmp: Path,
    shift: float = 0.021,
    row_delay_s: float = 25e-3 / (H - 1),
    direction: str = "top_to_bottom",
    bias=(0.004, -0.006, 0.003),
    M=None,
    frames: int = 40,
    points: int = 120,
    px_noise: float = 0.1,
    seed: int = 0,
    still: bool = False,
    gyro_seed: int | None = None,
    state_rotation: bool = True,
    stated_readout: float | None = 30e-3,
    speed: float = 0.0,
    rate_scale: float = 1.0,
) -> tuple[Recording, Tracks, dict]:
    """``(recording, tracks, truth)``; ``M`` maps IMU rates into the camera (default a signed
    permutation: x_cam = -y_imu, y_cam = -x_imu, z_cam = -z_imu). ``speed`` (m/s): the camera
    also moves along the first frame's optical axis (a car's forward motion) through points 3-30
    m away; ``rate_scale`` scales the body rates."""
    M = np.array([[0.0, -1, 0], [-1, 0, 0], [0, 0, -1]]) if M is None else np.asarray(M)
    rng = np.random.default_rng(seed)
    fps = 20.0
    stamps = 1.0 + np.arange(frames) / fps  # camera clock, first-read row
    # dense true motion (camera clock) for exact correspondences
    fine_t = np.arange(0.0, stamps[-1] + 1.0, 1e-4)
    w_imu = np.zeros((len(fine_t), 3)) if still else rate_scale * rates(fine_t, seed)
    w_cam = torch.from_numpy(w_imu @ M.T)
    T = torch.from_numpy(fine_t)
    q_fine = sample_orientations(T, w_cam)

    def rot(t_cam: np.ndarray) -> np.ndarray:
        return orientations_at(torch.from_numpy(t_cam), T, w_cam, q_fine).numpy()

    def row_t(i: np.ndarray, y: np.ndarray) -> np.ndarray:
        k = y if direction == "top_to_bottom" else (H - 1) - y
        return stamps[i] + k * row_delay_s

    kmat = np.array([[F, 0, (W - 1) / 2], [0, F, (H - 1) / 2], [0, 0, 1]])
    pair, xa, xb = [], [], []
    for i in range(frames - 1):
        a = np.stack([rng.uniform(10, W - 11, points), rng.uniform(10, H - 11, points)], 1)
        ray = np.linalg.solve(kmat, np.concatenate([a, np.ones((points, 1))], 1).T).T
        t_a = row_t(np.full(points, i), a[:, 1])
        depth = rng.uniform(3.0, 30.0, (points, 1))
        Xw = depth * np.einsum("nij,nj->ni", rot(t_a), ray) + speed * t_a[:, None] * [0, 0, 1.0]
        y = a[:, 1].copy()
        for _ in range(8):
            t_b = row_t(np.full(points, i + 1), y)
            Rb = rot(t_b)
            fb = np.einsum("nji,nj->ni", Rb, Xw - speed * t_b[:, None] * [0, 0, 1.0])
            uv = (fb @ kmat.T)[:, :2] / (fb @ kmat.T)[:, 2:3]
            y = uv[:, 1]
        ok = (uv[:, 0] > 2) & (uv[:, 0] < W - 3) & (uv[:, 1] > 2) & (uv[:, 1] < H - 3)
        pair.append(np.full(ok.sum(), i))
        xa.append(a[ok] + rng.normal(0, px_noise, (ok.sum(), 2)))
        xb.append(uv[ok] + rng.normal(0, px_noise, (ok.sum(), 2)))
    tracks = Tracks(
        np.concatenate(pair), np.concatenate(xa), np.concatenate(xb),
        np.stack([np.arange(frames - 1), np.arange(1, frames)], 1),
    )  # fmt: skip
    # the gyroscope: 200 Hz on the IMU clock (t_imu = t_cam + shift), bias and white noise
    imu_t = np.arange(0.5, stamps[-1] + 0.5, 1 / 200.0) + shift
    g_rng = np.random.default_rng(gyro_seed if gyro_seed is not None else seed + 100)
    true_w = (
        np.zeros((len(imu_t), 3)) if still else rate_scale * rates(imu_t - shift, gyro_seed or seed)
    )
    gyro = true_w + np.asarray(bias) + g_rng.normal(0, 1.7e-3, true_w.shape)
    T_cam_imu = np.eye(4)
    T_cam_imu[:3, :3] = M
    cam = RsCamera(
        intrinsics=np.array([F, F, (W - 1) / 2, (H - 1) / 2]),
        distortion_model="none",
        distortion=np.zeros(0),
        resolution=(W, H),
        T_cam_imu=T_cam_imu if state_rotation else None,
        timeshift_cam_imu_s=0.0,
        row_delay_s=None if stated_readout is None else stated_readout / (H - 1),
        source=tmp / "camchain.yaml",
        row_delay_source="stated",
        readout_direction="top_to_bottom",
    )
    ns = lambda s: np.rint(np.asarray(s) * 1e9).astype(np.int64)
    rec = Recording(
        root=tmp, format="euroc", camera=cam, camera_name="cam0", frame_ns=ns(stamps),
        images=[tmp / f"{i}.png" for i in range(frames)],
        imu=ImuSamples(ns(imu_t), gyro, np.zeros_like(gyro), tmp / "imu.csv"),
        exposure_ms=None, stamp_row="first", frames_source=tmp / "data.csv",
    )  # fmt: skip
    truth = {"shift": shift, "row_delay_s": row_delay_s, "direction": direction,
             "bias": np.asarray(bias), "M": M}  # fmt: skip
    return rec, tracks, truth
