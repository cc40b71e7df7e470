"""Fixtures of the dataset-generation tests: one small simulated recording and its processed set,
made once per test session (recording and processing are the slow parts)."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from src.data.prepare import prepare_dataset
from src.sim import record_dataset

SIM_FRAMES = 5
SIM_RAW_RESOLUTION = (320, 256)
SIZE = (320, 256)


@pytest.fixture(scope="session")
def sim_raw(tmp_path_factory) -> Path:
    """Raw TUM-RS layout of one simulated handheld sequence (``dataset-seq1``, 5 frames)."""
    root = tmp_path_factory.mktemp("prepare_sim_raw")
    record_dataset(
        root, seqs=(1,), frames=SIM_FRAMES, raw_resolution=SIM_RAW_RESOLUTION, progress=False
    )
    return root


@pytest.fixture(scope="session")
def sim_processed(sim_raw, tmp_path_factory) -> Path:
    """The processed set of ``sim_raw`` (an uninterrupted run with the default settings)."""
    out = tmp_path_factory.mktemp("prepare_sim_out")
    prepare_dataset(sim_raw, out, resolution=SIZE, progress=False)
    return out


@pytest.fixture
def raw_copy(sim_raw, tmp_path) -> Path:
    """A private copy of ``sim_raw`` that a test may damage."""
    dst = tmp_path / "raw"
    shutil.copytree(sim_raw, dst)
    return dst


def _checksums(root: Path, skip: tuple[str, ...] = ("prepare_summary.json",)) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name not in skip
    }


@pytest.fixture
def checksums():
    """``checksums(root)``: SHA-256 of every file below ``root`` (relative path -> digest),
    without ``prepare_summary.json`` (it holds the run's timings)."""
    return _checksums
