"""Fixtures of the raw TUM-RS reader tests: one tiny simulated recording."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from src.sim import record_dataset

SETTINGS = dict(seqs=[4], frames=3, seed=2, raw_resolution=[160, 128], progress=False)


@pytest.fixture(scope="session")
def tumrs_settings() -> dict:
    """Settings of the recording (record_dataset keyword arguments)."""
    return dict(SETTINGS)


@pytest.fixture(scope="session")
def recorded_seq(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("tumrs") / "raw"
    return record_dataset(out, **SETTINGS)[0]


@pytest.fixture
def seq_copy(recorded_seq: Path, tmp_path: Path) -> Path:
    """A writable copy of the recording (for corrupting files)."""
    dst = tmp_path / recorded_seq.name
    shutil.copytree(recorded_seq, dst)
    return dst
