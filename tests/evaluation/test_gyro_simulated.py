"""The gyro-integration reference on simulated sequences through the real processing chain:
exact on a noise-free rotation-only sequence, blind to translation."""

from __future__ import annotations

import numpy as np
import pytest

from src.evaluation.metrics import metric_dict
from src.evaluation.pipeline import evaluate_sequence
from tests.evaluation.sim_data import NOISE_FREE_IMU, simulated_sequence


@pytest.fixture(scope="module")
def rotation_seq(tmp_path_factory):
    root = tmp_path_factory.mktemp("sim_rotation")
    return simulated_sequence(root, preset="rotation", frames=12, imu=NOISE_FREE_IMU)


@pytest.fixture(scope="module")
def translation_sim_seq(tmp_path_factory):
    root = tmp_path_factory.mktemp("sim_translation")
    return simulated_sequence(root, preset="translation", frames=12, imu=NOISE_FREE_IMU)


def _gyro(seq, tmp_path) -> dict[str, float]:
    run = evaluate_sequence(seq, tmp_path, references=("gyro",), depth="gt", progress=False)
    return metric_dict([run.scores])


def test_gyro_exact_on_rotation_only(rotation_seq, tmp_path):
    m = _gyro(rotation_seq, tmp_path)
    key = f"test/seq{rotation_seq.seq_id:02d}"
    print("rotation:", {k: round(v, 4) for k, v in m.items() if k.startswith(key)})
    assert m[f"{key}/epe_input"] > 1.0  # a real rolling-shutter distortion
    # the residual is the processed flow's own error (optical flow + triangulation, ~0.1 px)
    assert m[f"{key}/gyro/epe"] < 0.05 * m[f"{key}/epe_input"]
    assert m[f"{key}/gyro/epe"] < 0.25
    assert m[f"{key}/gyro/ratio"] == 1.0


def test_gyro_blind_to_translation(translation_sim_seq, rotation_seq, tmp_path):
    m = _gyro(translation_sim_seq, tmp_path)
    key = f"test/seq{translation_sim_seq.seq_id:02d}"
    print("translation:", {k: round(v, 4) for k, v in m.items() if k.startswith(key)})
    assert m[f"{key}/epe_input"] > 0.1
    assert m[f"{key}/gyro/epe"] > 0.9 * m[f"{key}/epe_input"]
    rot = _gyro(rotation_seq, tmp_path / "r")
    rkey = f"test/seq{rotation_seq.seq_id:02d}"
    rel_rot = rot[f"{rkey}/gyro/epe"] / rot[f"{rkey}/epe_input"]
    assert m[f"{key}/gyro/epe"] / m[f"{key}/epe_input"] > 10 * rel_rot
    assert np.isfinite(m[f"{key}/gyro/epe"])
