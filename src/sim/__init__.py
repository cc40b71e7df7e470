"""The simulated rig: scene, trajectory, renderer, IMU and mocap models, dataset writers, truth.

``record_dataset(out_dir, ...)`` records TUM-RS-style (or WHU-style) sequences;
``SimTruth.load(seq_dir)`` gives the exact poses, biases and ray-cast depth of a recording.
"""

from src.sim.config import SimConfig
from src.sim.record import record, record_dataset
from src.sim.trajectory import PRESETS
from src.sim.truth import SimTruth

__all__ = ["PRESETS", "SimConfig", "SimTruth", "record", "record_dataset"]
