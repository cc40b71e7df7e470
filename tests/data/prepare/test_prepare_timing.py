"""``timing_camchain``: one rig calibration (e.g. ``python -m src.calibrate``'s camchain of one
recording) times every sequence the processing reads: its camera-IMU offset and row delay
replace the sequence's own, the values are the processed folder's settings, and a bad file is
refused with its name."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from src.data.prepare import prepare_dataset
from src.data.tumrs import read_rs_timing, read_sequence
from src.formats.processed import META_FILE
from src.formats.textio import RawFormatError
from src.utils.errors import InputNotFoundError
from tests.data.prepare.conftest import SIZE

SHIFT, DELAY = 0.004, 1.1e-4


def _chain(path, doc) -> str:
    path.write_text(yaml.safe_dump(doc))
    return str(path)


@pytest.fixture
def calibrated(sim_raw, tmp_path) -> str:
    """What src.calibrate writes for the RS camera: one block, offset and row delay filled."""
    rig = yaml.safe_load((sim_raw / "dataset-seq1" / "dso" / "camchain.yaml").read_text())
    block = {**rig["cam1"], "timeshift_cam_imu": SHIFT, "line_delay": DELAY}
    block.pop("T_cn_cnm1", None)
    return _chain(tmp_path / "camchain-imucam.yaml", {"cam1": block})


def test_read_sequence_takes_the_offset_override(sim_raw, calibrated):
    seq = sim_raw / "dataset-seq1"
    assert read_rs_timing(calibrated) == (SHIFT, DELAY)
    plain = read_sequence(seq)
    shifted = read_sequence(seq, row_delay_s=DELAY, timeshift_cam_imu_s=SHIFT)
    assert plain.calib.cam1.timeshift_cam_imu == 0.0  # the simulator states no offset
    np.testing.assert_array_equal(shifted.imu_ns, plain.imu_ns - round(SHIFT * 1e9))
    assert shifted.row_delay_s == DELAY and shifted.calib.cam1.timeshift_cam_imu == SHIFT


def test_prepare_with_a_timing_camchain(sim_raw, sim_processed, calibrated, tmp_path):
    out = tmp_path / "out"
    prepare_dataset(sim_raw, out, resolution=SIZE, progress=False, timing_camchain=calibrated)
    meta = json.loads((out / "seq01" / "cam1" / META_FILE).read_text())
    assert meta["options"]["timing_camchain"] == {
        "timeshift_cam_imu_s": SHIFT,
        "row_delay_s": DELAY,
    }
    assert meta["raw"]["row_delay_s"] == DELAY
    plain = json.loads((sim_processed / "seq01" / "cam1" / META_FILE).read_text())
    assert "timing_camchain" not in plain["options"]  # folders made without it stay valid
    a = np.load(out / "seq01" / "cam1" / "imu_cam1_v1.npy")
    b = np.load(sim_processed / "seq01" / "cam1" / "imu_cam1_v1.npy")
    assert a.shape == b.shape and not np.allclose(a, b)  # the rows read other IMU samples
    # a rerun with another calibration is refused, naming the setting
    block = yaml.safe_load(Path(calibrated).read_text())["cam1"]
    other = _chain(tmp_path / "other.yaml", {"cam1": {**block, "timeshift_cam_imu": 0.001}})
    with pytest.raises(ValueError, match="options"):
        prepare_dataset(sim_raw, out, resolution=SIZE, progress=False, timing_camchain=other)


def test_bad_timing_camchains_are_refused(tmp_path, calibrated):
    with pytest.raises(InputNotFoundError, match=r"missing\.yaml: timing camchain not found "
                                                 r"\(python -m src\.calibrate"):  # fmt: skip
        read_rs_timing(tmp_path / "missing.yaml")
    block = yaml.safe_load(Path(calibrated).read_text())["cam1"]
    btt = _chain(tmp_path / "btt.yaml", {"cam1": {**block, "readout_direction": "bottom_to_top"}})
    with pytest.raises(RawFormatError, match=r"btt\.yaml: cam1 reads bottom_to_top"):
        read_rs_timing(btt)
    two = _chain(tmp_path / "two.yaml", {"cam0": block, "cam2": block})
    with pytest.raises(
        RawFormatError, match=r"two.yaml: no camera block 'cam1' \(blocks: cam0, cam2\)"
    ):
        read_rs_timing(two)
    with pytest.raises(RawFormatError, match=r"empty\.yaml: not a Kalibr camchain"):
        read_rs_timing(_chain(tmp_path / "empty.yaml", ["x"]))
    one = _chain(tmp_path / "one.yaml", {"cam0": {**block, "timeshift_cam_imu": -0.002}})
    assert read_rs_timing(one) == (-0.002, DELAY)  # a single block is the RS camera
