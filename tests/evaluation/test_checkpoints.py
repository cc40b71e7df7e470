"""Weights-only checkpoint reading: OmegaConf hyper-parameters allowed, other objects refused."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from src.models.checkpoints import CheckpointError, run_dir_of, safe_load_checkpoint


class NotAllowed:
    """Any class outside the allow-list: unpickling it would run arbitrary code paths."""


def test_omegaconf_hyper_parameters_load(tmp_path: Path):
    p = tmp_path / "a.ckpt"
    hp = {
        "phases": OmegaConf.create([{"loss": "pose", "lr": 1e-3}]),
        "cfg": OmegaConf.create({"x": [1, None]}),
    }
    torch.save({"state_dict": {"w": torch.ones(2)}, "hyper_parameters": hp}, p)
    with pytest.raises(Exception, match="Unsupported global"):
        torch.load(p, weights_only=True)  # why the allow-list exists
    data = safe_load_checkpoint(p)
    assert data["hyper_parameters"]["phases"][0]["lr"] == 1e-3
    assert torch.equal(data["state_dict"]["w"], torch.ones(2))


def test_arbitrary_objects_and_non_checkpoints_refused(tmp_path: Path):
    bad = tmp_path / "bad.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"obj": NotAllowed()}}, bad)
    with pytest.raises(
        CheckpointError, match=r"bad\.ckpt: cannot be read as a weights-only checkpoint"
    ):
        safe_load_checkpoint(bad)
    plain = tmp_path / "plain.ckpt"
    torch.save({"w": torch.zeros(1)}, plain)
    with pytest.raises(CheckpointError, match=r"plain\.ckpt: not a Lightning checkpoint"):
        safe_load_checkpoint(plain)
    with pytest.raises(CheckpointError, match=r"no \.hydra/config\.yaml in any parent folder"):
        run_dir_of(plain)
