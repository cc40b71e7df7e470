"""A bottom-to-top readout: the row rule, the camchain key, the simulator and the gyro
correction honour it; top-to-bottom stays the default and existing files unchanged."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from src.correct import correct
from src.formats.kalibr import camchain_block, camera_from_camchain
from src.formats.recording import RecordingError
from src.formats.sensor import row_time_s
from src.sim import record_dataset
from src.sim.config import SimConfig
from src.sim.truth import SimTruth
from src.utils.errors import UserError
from tests.conftest import compose_config

RAW = (320, 256)


def test_row_rule_both_directions():
    rows = np.array([0.0, 10.5, 255.0])
    np.testing.assert_allclose(row_time_s(1.0, rows, 1e-4), 1.0 + rows * 1e-4)
    np.testing.assert_allclose(
        row_time_s(1.0, rows, 1e-4, "bottom_to_top", 256), 1.0 + (255 - rows) * 1e-4
    )
    with pytest.raises(ValueError, match="needs rows"):
        row_time_s(1.0, rows, 1e-4, "bottom_to_top")
    with pytest.raises(ValueError, match="readout_direction"):
        row_time_s(1.0, rows, 1e-4, "left_to_right", 256)


def test_camchain_states_the_direction_only_when_bottom_to_top(tmp_path):
    rec = record_dataset(tmp_path / "r", seqs=(1,), frames=2, raw_resolution=(160, 128),
                         fmt="euroc", progress=False)[0]  # fmt: skip
    text = (rec / "camchain-imucam.yaml").read_text()
    assert "readout_direction" not in text  # existing camchains stay as Kalibr writes them
    doc = yaml.safe_load(text)
    cam = camera_from_camchain(rec / "camchain-imucam.yaml", doc, "cam0")
    assert cam.readout_direction == "top_to_bottom"
    btt = camchain_block(cam.with_overrides(readout_direction="bottom_to_top"))
    assert btt["readout_direction"] == "bottom_to_top"
    back = camera_from_camchain(tmp_path / "x.yaml", {"cam0": btt}, "cam0")
    assert back.readout_direction == "bottom_to_top"
    with pytest.raises(RecordingError, match="readout_direction"):
        camera_from_camchain(tmp_path / "x.yaml", {"cam0": {**btt, "readout_direction": "up"}},
                             "cam0")  # fmt: skip


def test_simulator_records_bottom_to_top_in_euroc_only(tmp_path):
    with pytest.raises(UserError, match="format=euroc only"):
        SimConfig.from_mapping({"readout_direction": "bottom_to_top", "format": "tumrs"})
    seq = record_dataset(
        tmp_path / "b", seqs=(1,), frames=2, raw_resolution=(160, 128), fmt="euroc",
        progress=False, readout_direction="bottom_to_top",
    )[0]  # fmt: skip
    truth = SimTruth.load(seq)
    tau = truth.row_tau(int(truth.frame_ns[0])).numpy()
    assert tau[-1] < tau[0]  # the last row is read first
    np.testing.assert_allclose(tau[0] - tau[-1], truth.row_delay_s * 127, rtol=1e-9)


def _correct(tmp_path, seq, name, overrides):
    cfg = compose_config(
        "correct",
        [f"input={seq}", f"out_dir={tmp_path / name}", "method=gyro", "score=true",
         "progress=false", "extras.print_config=false", "timing=stated", *overrides],
        output_dir=tmp_path / f"hydra_{name}",
    )  # fmt: skip
    return correct(cfg)["score"]


def test_gyro_correction_honours_a_bottom_to_top_readout(tmp_path):
    seq = record_dataset(
        tmp_path / "rec", seqs=(1,), frames=5, seed=2, preset="rotation", raw_resolution=RAW,
        fmt="euroc", progress=False, readout_s=0.025, readout_direction="bottom_to_top",
    )[0]  # fmt: skip
    right = _correct(tmp_path, seq, "right", [])
    wrong = _correct(tmp_path, seq, "wrong", ["readout_direction=top_to_bottom"])
    assert right["epe_corrected"] < 0.1 * right["epe_input"]
    assert wrong["epe_corrected"] > 0.9 * wrong["epe_input"]
