"""EPE / Ratio definitions and the Table 2 layout, on hand-computed numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from src.evaluation.metrics import (
    SequenceScores,
    epe_per_image,
    metric_dict,
    ratio,
    table_csv,
    table_markdown,
)


def test_epe_per_image_masks_unknown_gt_and_undefined_prediction():
    gt = torch.zeros(2, 2, 3, 2, dtype=torch.float64)
    gt[0, ..., 0] = 3.0  # every pixel off by (3, 4) -> 5 px
    gt[0, ..., 1] = 4.0
    gt[0, 0, 0] = math.nan  # unknown: left out
    pred = torch.zeros_like(gt)
    pred[0, 1, 2] = math.nan  # prediction undefined: left out, counted in coverage
    gt[1] = math.nan  # image without any known pixel
    epe, cov = epe_per_image(pred, gt)
    assert epe[0].item() == pytest.approx(5.0, abs=1e-12)
    assert cov[0].item() == pytest.approx(4 / 5, abs=1e-12)
    assert math.isnan(epe[1].item()) and math.isnan(cov[1].item())


def test_epe_per_image_rejects_shape_mismatch():
    with pytest.raises(
        ValueError, match=r"flow_pred and flow_gt must both have shape \(B, H, W, 2\)"
    ):
        epe_per_image(torch.zeros(1, 2, 3, 2), torch.zeros(1, 3, 2, 2))


def test_ratio_is_strict_and_skips_nan():
    assert ratio(
        np.array([1.0, 2.0, 3.0, np.nan]), np.array([2.0, 2.0, 4.0, 1.0])
    ) == pytest.approx(2 / 3)
    assert math.isnan(ratio(np.array([np.nan]), np.array([1.0])))


def _scores() -> list[SequenceScores]:
    s2 = SequenceScores(
        2, np.array([4.0, 6.0]), {"model": np.array([1.0, 7.0]), "gyro": np.array([2.0, 2.0])}
    )
    s7 = SequenceScores(7, np.array([2.0]), {"model": np.array([1.0]), "gyro": np.array([3.0])})
    return [s2, s7]


def test_metric_dict_keys_and_values():
    m = metric_dict(_scores())
    assert m["test/seq02/epe_input"] == 5.0
    assert m["test/seq02/epe"] == 4.0 and m["test/seq02/model/epe"] == 4.0
    assert m["test/seq02/ratio"] == 0.5
    assert m["test/seq02/gyro/epe"] == 2.0 and m["test/seq02/gyro/ratio"] == 1.0
    # only the primary method gets the short keys; every method its own
    per_method = [
        f"test/seq02/{m}/{k}" for m in ("model", "gyro") for k in ("epe", "ratio", "coverage")
    ]
    short = ["test/seq02/epe_input", "test/seq02/n_frames", "test/seq02/epe", "test/seq02/ratio"]
    assert sorted(k for k in m if k.startswith("test/seq02/")) == sorted(short + per_method)
    assert m["test/seq07/ratio"] == 1.0
    assert m["test/epe_input"] == pytest.approx(4.0)  # over all 3 images
    assert m["test/epe"] == pytest.approx(3.0)
    assert m["test/ratio"] == pytest.approx(2 / 3)
    assert m["test/gyro/epe"] == pytest.approx(7 / 3)


def test_table_markdown_layout_and_csv():
    md = table_markdown(_scores(), labels={"model": "Ours", "gyro": "Gyro"})
    lines = md.strip().splitlines()
    assert lines[0] == "| Seq. | | Input | Ours | Gyro |"
    assert lines[2] == "| 02 | EPE | 5.000 | 4.000 | **2.000** |"
    assert lines[3] == "| | Ratio | - | 50.0% | **100.0%** |"
    assert lines[4] == "| 07 | EPE | 2.000 | **1.000** | 3.000 |"
    csv = table_csv(_scores()).splitlines()
    assert csv[0] == "seq,metric,input,model,gyro"
    assert csv[1] == "2,epe,5,4,2"
    assert csv[2] == "2,ratio,,0.5,1"
