"""Tiny processed folders with known flows, written with the project's writer.

The flows are computed here independently of ``src.geometry`` (numpy + ``cv2.Rodrigues``, float64)
so that the pipeline's numbers can be checked against them exactly.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from src.data.prepare.writer import SequenceWriter

W, H = 12, 8
FX, FY, CX, CY = 10.0, 11.0, 5.5, 3.5
DEPTH = 2.0


def reference_flow(row_poses: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """``(H, 6)`` row poses, ``(H, W)`` depth -> ``(H, W, 2)`` RS->GS1 flow (lut[v, u] = v)."""
    K = np.array([[FX, 0, CX], [0, FY, CY], [0, 0, 1.0]])
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    pix = np.stack([u, v, np.ones_like(u)], -1)
    X = depth[..., None] * (pix @ np.linalg.inv(K).T)
    out = np.empty((H, W, 2))
    for r in range(H):  # one Rodrigues per row (test reference, not production code)
        R, _ = cv2.Rodrigues(row_poses[r, 3:])
        x = (X[r] @ R.T + row_poses[r, :3]) @ K.T
        out[r] = x[:, :2] / x[:, 2:] - pix[r, :, :2]
    return out


def write_sequence(
    root: Path,
    seq_id: int,
    row_poses: np.ndarray,
    gyro: np.ndarray,
    nan_pixels: dict[int, list[tuple[int, int]]] | None = None,
    images: np.ndarray | None = None,
) -> Path:
    """Write ``root/seqNN`` with constant depth ``DEPTH``, identity LUT and the given row poses.

    Args:
        row_poses: ``(n, H, 6)``.
        gyro: ``(n, H, 3)`` row gyroscope (accelerometer: gravity along +y).
        nan_pixels: frame -> [(v, u)] pixels of unknown flow and depth.
        images: ``(n, H, W)`` uint8 RS images (default: a ramp); GS1 = the same.
    """
    n = len(row_poses)
    writer = SequenceWriter(root, seq_id)
    writer.prepare_folders()
    poses = writer.open_rows("row_poses", n, H)
    poses[:] = row_poses
    writer.commit_rows("row_poses", poses)
    imu = writer.open_rows("row_imu", n, H)
    imu[..., :3] = gyro
    imu[..., 3:] = [0.0, 9.81, 0.0]
    writer.commit_rows("row_imu", imu)
    lut = np.repeat(np.arange(H)[:, None], W, 1)
    world = np.tile([0, 0, 0, 0, 0, 0, 1.0], (n, 1))
    world[:, 0] = np.arange(n) * 0.1
    writer.write_sequence(np.array([FX, FY, CX, CY, -0.1]), lut, np.arange(n) + 5, world)
    if images is None:
        images = np.tile((np.arange(W) * 20).astype(np.uint8), (n, H, 1))
    for i in range(n):
        depth = np.full((H, W), DEPTH)
        flow = reference_flow(row_poses[i].astype(np.float32).astype(np.float64), depth)
        for v, u in (nan_pixels or {}).get(i, []):
            depth[v, u] = np.nan
            flow[v, u] = np.nan
        writer.write_frame(i, images[i], images[i], depth, flow, flow)
    return writer.seq_dir


@pytest.fixture
def translation_seq(tmp_path: Path) -> tuple[Path, np.ndarray, dict]:
    """seq03: three frames of pure x-translation ``t_x = c_i * v`` (c = 0.01, 0.02, 0), zero gyro.

    Flow: ``du = FX c_i v / DEPTH``, ``dv = 0``; frame 0 has two pixels of unknown flow.
    """
    c = np.array([0.01, 0.02, 0.0])
    poses = np.zeros((3, H, 6))
    poses[..., 0] = c[:, None] * np.arange(H)[None]
    nan = {0: [(0, 11), (7, 0)]}
    path = write_sequence(tmp_path / "processed", 3, poses, np.zeros((3, H, 3)), nan)
    return path, c, nan
