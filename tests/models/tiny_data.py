"""Tiny processed folders for the training tests (written once per session, seconds).

Geometry-consistent by construction (``src.data.datamodules.synthetic``): random depth and small
constant-velocity row poses, flow from :func:`src.geometry.rs_to_gs_flow` through a bent LUT.
"""

from __future__ import annotations

from pathlib import Path

from src.data.datamodules.synthetic import write_synthetic_processed

# sequences 1, 2 (quick start test) and 7 (paper test), 64 x 64, 10 frames each
TINY_SEQS = (1, 2, 7)
TINY_SIZE = (64, 64)
TINY_FRAMES = 10


def write_tiny(root: Path, **kwargs) -> Path:
    """Write the tiny set into ``root`` and return it."""
    opts = {"seqs": TINY_SEQS, "n_frames": TINY_FRAMES, "size": TINY_SIZE, "seed": 0, **kwargs}
    write_synthetic_processed(root, **opts)
    return root
