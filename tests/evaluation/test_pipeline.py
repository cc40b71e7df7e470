"""The pipeline's EPE / Ratio on tiny processed folders with known flows."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from src.data.processed import open_processed_sequence
from src.evaluation.metrics import metric_dict
from src.evaluation.pipeline import evaluate_sequence
from tests.evaluation.conftest import H, write_sequence


def test_references_on_translation_exact_numbers(translation_seq, tmp_path):
    path, _, _ = translation_seq
    seq = open_processed_sequence(path)
    run = evaluate_sequence(seq, tmp_path / "run", depth="gt", row_delay_s=1e-4, progress=False)
    s = run.scores
    # du = FX c v / DEPTH = 5 c v; frame 0 misses pixels (v=0, u=11) and (v=7, u=0)
    expected_input = [(12 * 0.05 * 28 - 0.05 * 7) / 94, 0.1 * 3.5, 0.0]
    np.testing.assert_allclose(s.input_epe, expected_input, atol=1e-6)
    # zero gyro -> zero flow: no better than the input; oracle poses + gt depth -> the gt flow
    np.testing.assert_allclose(s.epe["gyro"], expected_input, atol=1e-6)
    np.testing.assert_allclose(s.epe["oracle"], 0.0, atol=1e-5)
    m = metric_dict([s])
    assert m["test/seq03/epe_input"] == pytest.approx(0.175, abs=1e-6)
    assert m["test/seq03/gyro/ratio"] == 0.0
    assert m["test/seq03/oracle/ratio"] == pytest.approx(2 / 3)  # frame 2: 0 < 0 is no improvement
    # the first method's corrected images are written (identity-free ramp: readable PNGs)
    assert len(run.images) == 3 and all(p.is_file() for p in run.images)
    img = cv2.imread(str(run.images[1]), cv2.IMREAD_UNCHANGED)
    assert img.shape == (H, 12) and img.dtype == np.uint8


def test_gyro_reference_exact_on_rotation_only(tmp_path):
    rng = np.random.default_rng(3)
    dt = 4e-3
    w = rng.normal(0, 2.0, (2, 3))  # rad/s, constant per frame
    v = np.arange(H)
    poses = np.zeros((2, H, 6))
    poses[..., 3:] = w[:, None] * (v * dt)[None, :, None]
    gyro = np.repeat(w[:, None], H, 1)
    path = write_sequence(tmp_path / "p", 4, poses, gyro)
    run = evaluate_sequence(
        open_processed_sequence(path),
        tmp_path / "run",
        references=("gyro",),
        depth="gt",
        row_delay_s=dt,
        progress=False,
    )
    assert run.scores.input_epe.min() > 0.1
    np.testing.assert_allclose(run.scores.epe["gyro"], 0.0, atol=2e-4)


def test_bad_arguments_are_named(translation_seq, tmp_path):
    seq = open_processed_sequence(translation_seq[0])
    with pytest.raises(ValueError, match="depth=pred needs depth_ckpt"):
        evaluate_sequence(seq, tmp_path, references=("oracle",), progress=False)
    # the gyro reference needs no depth at all
    run = evaluate_sequence(seq, tmp_path, references=("gyro",), save_images="none", progress=False)
    assert run.images == [] and np.isfinite(run.scores.epe["gyro"]).all()
    with pytest.raises(ValueError, match=r"references: unknown \['smarsc'\]"):
        evaluate_sequence(seq, tmp_path, references=("smarsc",), depth="gt", progress=False)
