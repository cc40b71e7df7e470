"""One home for each default of the entry configs (issue 30, item 5): the options dataclasses
(and constants) hold them, Hydra's ConfigStore hands them to the composed config, and the YAML
files restate none of them."""

from __future__ import annotations

from dataclasses import asdict

import pytest
import yaml
from omegaconf import OmegaConf

from src.inference.options import (
    CorrectError,
    ExportOptions,
    VideoEncoder,
    check_config,
    export_options,
)
from tests.conftest import ROOT, compose_config


def _yaml_keys(name: str) -> set[str]:
    return set(yaml.safe_load((ROOT / "conf" / f"{name}.yaml").read_text()))


def test_export_options_have_one_home():
    cfg = compose_config("export", [])
    defaults = asdict(ExportOptions())
    assert {k: cfg[k] for k in defaults} == defaults
    assert not _yaml_keys("export") & set(defaults)
    assert compose_config("export", ["check_batch=3"]).check_batch == 3
    # a mapping of some keys (the tests' and the benchmarks' way to call run_export)
    opts = export_options(OmegaConf.create({"ckpt": "a.ckpt", "format": "torchscript"}))
    assert opts == ExportOptions(ckpt="a.ckpt", format="torchscript")


def test_video_encoder_has_one_home(tmp_path):
    cfg = compose_config("correct", [])
    assert cfg.video_encoder == asdict(VideoEncoder())
    assert "video_encoder" not in _yaml_keys("correct")
    cfg = compose_config("correct", ["video_encoder.crf=23", "video_encoder.preset=veryfast"])
    assert cfg.video_encoder == {"crf": 23, "preset": "veryfast"}
    cfg = compose_config(
        "correct", [f"input={tmp_path}", f"out_dir={tmp_path / 'o'}", "video_encoder.crf=99"]
    )
    with pytest.raises(CorrectError, match=r"^video_encoder.crf=99: must be in \[0, 51\]$"):
        check_config(cfg)


def test_prepare_resolution_has_one_home():
    from src.data.prepare import RESOLUTION, prepare_dataset

    assert tuple(compose_config("prepare", []).resolution) == RESOLUTION
    assert "resolution" not in _yaml_keys("prepare")
    assert prepare_dataset.__defaults__[0] == RESOLUTION
    assert list(compose_config("prepare", ["resolution=[160,128]"]).resolution) == [160, 128]
