"""LightningDataModules: processed sequences (``tumrs``, ``sim_tumrs``), simulated sequences of
many rigs (``sim_rigs``) and the WHU test set."""

from src.data.datamodules.processed import (
    ProcessedDataModule,
    ProcessedFrames,
    SimTumRsDataModule,
    SizeBatchSampler,
    split_frames,
)
from src.data.datamodules.rigs import SimRigsDataModule
from src.data.datamodules.whu import WhuDataModule

__all__ = [
    "ProcessedDataModule",
    "ProcessedFrames",
    "SimRigsDataModule",
    "SimTumRsDataModule",
    "SizeBatchSampler",
    "WhuDataModule",
    "split_frames",
]
