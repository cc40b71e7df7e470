"""LightningDataModules: processed sequences (``tumrs``, ``sim_tumrs``) and the WHU test set."""

from src.data.datamodules.processed import (
    ProcessedDataModule,
    ProcessedFrames,
    SimTumRsDataModule,
    split_frames,
)
from src.data.datamodules.whu import WhuDataModule

__all__ = [
    "ProcessedDataModule",
    "ProcessedFrames",
    "SimTumRsDataModule",
    "WhuDataModule",
    "split_frames",
]
