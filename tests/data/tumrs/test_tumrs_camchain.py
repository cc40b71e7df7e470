"""One camchain reader: ``src.prepare`` (``read_sequence``) and ``src.correct``
(``open_recording``) time one TUM-RS recording alike and refuse the same bad camchains."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from src.data.recording import open_recording
from src.data.rectify import build_rectification
from src.data.tumrs import RawFormatError, read_sequence
from src.data.undistort import build_undistortion
from src.formats.kalibr import rig_camchain_text, rig_from_camchain
from src.formats.recording import RecordingError
from src.formats.sensor import TUM_READOUT_S, processed_row_delay_s
from src.sim import record_dataset
from src.sim.rig import scaled_rig

RAW = (160, 128)


def _timings(seq: Path, **override) -> tuple[float, float]:
    """Row delay of cam1 as src.prepare and as src.correct read it."""
    raw = read_sequence(seq, row_delay_s=override.get("row_delay_s"))
    rec = open_recording(seq, **override)
    return raw.row_delay_s, rec.camera.row_delay_s


def _edit_cam1(seq: Path, **keys) -> None:
    path = seq / "dso" / "camchain.yaml"
    doc = yaml.safe_load(path.read_text())
    for key, value in keys.items():
        if value is None:
            doc["cam1"].pop(key, None)
        else:
            doc["cam1"][key] = value
    path.write_text(yaml.safe_dump(doc, sort_keys=False))


@pytest.fixture(scope="module")
def fast_readout(tmp_path_factory) -> Path:
    """A TUM-RS recording whose readout (20 ms) is not the TUM sensor's (30.15 ms)."""
    out = tmp_path_factory.mktemp("readout") / "raw"
    return record_dataset(
        out, seqs=[1], frames=2, seed=3, raw_resolution=list(RAW), progress=False, readout_s=0.02
    )[0]


@pytest.fixture
def seq(fast_readout: Path, tmp_path: Path) -> Path:
    dst = tmp_path / fast_readout.name
    shutil.copytree(fast_readout, dst)
    return dst


def test_prepare_and_correct_time_one_recording_alike(seq: Path):
    want = 0.02 / (RAW[1] - 1)
    # the simulator states its row delay in cam1; both readers honour it
    assert _timings(seq) == (want, want)
    raw = read_sequence(seq)
    assert raw.row_delay_source == "cam1.line_delay in camchain.yaml"
    # the processed row delay of prepare = the row spacing src.correct resamples to
    size = (64, 32)
    rec = open_recording(seq)
    assert processed_row_delay_s(raw.row_delay_s, RAW[1], size[1]) == pytest.approx(
        build_undistortion(rec.camera, size).row_delay_s, rel=1e-15
    )
    # readout_s in the block: line_delay * (H - 1)
    _edit_cam1(seq, line_delay=None, readout_s=0.024)
    assert _timings(seq) == (0.024 / (RAW[1] - 1),) * 2
    # no readout key (the real dataset's camchain): the TUM sensor's readout, in both
    _edit_cam1(seq, readout_s=None)
    assert _timings(seq) == (TUM_READOUT_S / (RAW[1] - 1),) * 2
    # an override wins over the file, alike
    _edit_cam1(seq, line_delay=1e-4)
    assert _timings(seq, row_delay_s=5e-5) == (5e-5, 5e-5)


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"resolution": [160, True]}, r"cam1\.resolution must be \[W, H\] integers > 1"),
        ({"resolution": [160, 1]}, r"cam1\.resolution must be \[W, H\] integers > 1"),
        ({"timeshift_cam_imu": True}, r"cam1\.timeshift_cam_imu must be a finite number of sec"),
        ({"line_delay": True}, r"cam1\.line_delay must be a finite number of seconds > 0"),
        ({"line_delay": -1e-5}, r"cam1\.line_delay must be a finite number of seconds > 0"),
        ({"readout_s": 0.02}, r"cam1 gives \['line_delay', 'readout_s'\]; give one readout key"),
        (
            {"T_cam_imu": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},
            r"cam1\.T_cam_imu must be a rigid transform",
        ),
    ],
)
def test_one_rule_for_a_bad_camchain(seq: Path, keys, message):
    _edit_cam1(seq, **keys)
    with pytest.raises(RawFormatError, match=message):
        read_sequence(seq)
    with pytest.raises(RecordingError, match=message):
        open_recording(seq)


def test_stereo_parts_of_the_rig(seq: Path):
    """What only the stereo processing needs: both cameras equidistant, a rigid T_cn_cnm1."""
    bad = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]
    _edit_cam1(seq, T_cn_cnm1=bad)
    with pytest.raises(RawFormatError, match=r"cam1\.T_cn_cnm1 must be a rigid transform"):
        read_sequence(seq)
    open_recording(seq)  # correcting cam1 alone does not need it
    _edit_cam1(seq, distortion_model="radtan", T_cn_cnm1=np.eye(4).tolist())
    with pytest.raises(RawFormatError, match=r"cam1\.distortion_model must be 'equidistant'"):
        read_sequence(seq)
    assert open_recording(seq).camera.distortion_model == "radtan"


def test_rig_camchain_round_trip(tmp_path: Path):
    """The one writer and the one reader: the rig, its row delay and time shift come back
    exactly, and rectify as the simulator's rig does."""
    rig = scaled_rig(RAW)
    path = tmp_path / "camchain.yaml"
    path.write_text(rig_camchain_text(rig, 1.25e-4, timeshift_cam_imu=-0.003))
    got, cam1 = rig_from_camchain(path)
    for name in ("cam0", "cam1"):
        a, b = getattr(got, name), getattr(rig, name)
        np.testing.assert_array_equal(a.intrinsics, b.intrinsics)
        np.testing.assert_array_equal(a.distortion, b.distortion)
        np.testing.assert_array_equal(a.T_cam_imu, b.T_cam_imu)
        assert a.resolution == b.resolution and a.timeshift_cam_imu == -0.003
    np.testing.assert_array_equal(got.T_cn_cnm1, rig.T_cn_cnm1)
    assert (
        cam1.row_delay_s == 1.25e-4 and cam1.row_delay_source == "cam1.line_delay in camchain.yaml"
    )
    assert "line_delay" not in yaml.safe_load(path.read_text())["cam0"]  # global shutter
    np.testing.assert_array_equal(
        build_rectification(got, (64, 64)).camera, build_rectification(rig, (64, 64)).camera
    )
