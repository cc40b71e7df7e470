"""LightningDataModules: processed sequences (``tumrs``, ``sim_tumrs``) and the WHU test set."""

from src.data.datamodules.processed import (
    ProcessedDataModule,
    ProcessedFrames,
    SimTumRsDataModule,
    split_frames,
)

__all__ = ["ProcessedDataModule", "ProcessedFrames", "SimTumRsDataModule", "split_frames"]
