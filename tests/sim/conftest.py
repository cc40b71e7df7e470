"""Fixtures of the simulator tests: tiny recordings (160 x 128, a few frames)."""

from __future__ import annotations

from pathlib import Path

import pytest

from src.sim import record_dataset

TINY = dict(frames=3, raw_resolution=(160, 128), progress=False)
NOISE_FREE = dict(
    imu=dict(
        gyro_noise_density=0.0,
        acc_noise_density=0.0,
        gyro_bias_init_std=0.0,
        acc_bias_init_std=0.0,
        gyro_bias_rw=0.0,
        acc_bias_rw=0.0,
    ),
    mocap=dict(pos_noise_std=0.0, rot_noise_std=0.0),
)


def _tree_bytes(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


@pytest.fixture(scope="session")
def tree_bytes():
    """``tree_bytes(root)``: relative path -> content of every file under ``root``."""
    return _tree_bytes


@pytest.fixture(scope="session")
def tiny() -> dict:
    """Settings of the tiny recordings (160 x 128, 3 frames, no progress bar)."""
    return dict(TINY)


@pytest.fixture(scope="session")
def tiny_recording(tmp_path_factory) -> Path:
    """Seqs 1 and 2 (2 has trimmed mocap), 3 frames, default noise, seed 0."""
    out = tmp_path_factory.mktemp("sim") / "raw"
    record_dataset(out, seqs=(1, 2), seed=0, **TINY)
    return out


@pytest.fixture(scope="session")
def noise_free_recording(tmp_path_factory) -> Path:
    """Seq 1, 20 frames (1 s of IMU / mocap), perfect IMU and mocap."""
    out = tmp_path_factory.mktemp("sim_nf") / "raw"
    record_dataset(
        out, seqs=(1,), seed=3, frames=20, raw_resolution=(80, 64), progress=False, **NOISE_FREE
    )
    return out / "dataset-seq1"
