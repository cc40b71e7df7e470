"""Short simulated sequences, recorded (``src.sim``) and processed (``src.data.prepare``) in
seconds, for the tests that need real rendered images and the real processing chain."""

from __future__ import annotations

from pathlib import Path

from src.data.prepare import prepare_dataset
from src.data.processed import ProcessedSequence, open_processed_sequence
from src.sim import record_dataset

NOISE_FREE_IMU = {
    "gyro_noise_density": 0.0,
    "acc_noise_density": 0.0,
    "gyro_bias_init_std": 0.0,
    "acc_bias_init_std": 0.0,
    "gyro_bias_rw": 0.0,
    "acc_bias_rw": 0.0,
}


def simulated_sequence(
    root: Path,
    preset: str = "handheld",
    frames: int = 16,
    raw_resolution: tuple[int, int] = (320, 256),
    resolution: tuple[int, int] = (160, 128),
    seed: int = 0,
    seq: int = 1,
    **overrides,
) -> ProcessedSequence:
    """Record sequence ``seq`` into ``root/raw``, process it into ``root/processed``, open it."""
    record_dataset(
        root / "raw",
        seqs=(seq,),
        frames=frames,
        seed=seed,
        preset=preset,
        raw_resolution=raw_resolution,
        progress=False,
        workers=1,
        **overrides,
    )
    prepare_dataset(root / "raw", root / "processed", resolution=resolution, progress=False)
    return open_processed_sequence(root / "processed" / f"seq{seq:02d}")
