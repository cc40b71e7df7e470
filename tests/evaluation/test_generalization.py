"""Paper §4.4 on simulated WHU-style sequences: conversion, per-group metrics, Fig. 8."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from src.evaluation.generalization import fig8
from tests.conftest import compose_config


def test_fig8_layout_and_red_edges():
    """Top row: the RS images, bottom row: the corrected ones, each column with its own GS
    image's Canny edges in red; white separators. Every input differs, so a swapped panel, row
    or edge map fails."""
    h, w, gap = 20, 30, 4
    gs = [np.zeros((h, w), np.uint8) for _ in range(2)]
    gs[0][5:15, 4:12] = 200  # a square on the left: Canny edges on its border
    gs[1][3:10, 16:27] = 200  # another one, on the right
    rs = [np.full((h, w), 10 + i, np.uint8) for i in range(2)]
    corrected = [np.full((h, w), 100 + i, np.uint8) for i in range(2)]
    img = fig8(rs, corrected, gs, gap=gap)
    assert img.shape == (2 * h + gap, 2 * w + gap, 3) and img.dtype == np.uint8
    red = np.array([0, 0, 255], np.uint8)
    for r, row in enumerate((rs, corrected)):
        for c in range(2):
            panel = img[r * (h + gap) : r * (h + gap) + h, c * (w + gap) : c * (w + gap) + w]
            edges = cv2.Canny(gs[c], 50, 150) > 0  # the reference, computed independently
            assert edges.sum() > 20
            np.testing.assert_array_equal(panel[edges], np.broadcast_to(red, (edges.sum(), 3)))
            np.testing.assert_array_equal(panel[~edges], np.full(((~edges).sum(), 3), row[c][0, 0]))
    assert (img[:, w : w + gap] == 255).all() and (img[h : h + gap] == 255).all()


@pytest.fixture(scope="module")
def whu_run(tmp_path_factory):
    from src.eval import evaluate

    tmp = tmp_path_factory.mktemp("whu")
    cfg = compose_config(
        "eval",
        [
            "experiment=generalization_whu",
            "depth=gt",
            "references=[gyro,oracle]",
            "whu.frames=8",
            "whu.raw_resolution=[320,256]",
            "whu.resolution=[160,128]",
            "+whu.sim.imu={gyro_noise_density:0.0}",
            f"whu.processed_dir={tmp / 'processed'}",
            f"whu.groups.rotation.root={tmp / 'rotation'}",
            f"whu.groups.translation.root={tmp / 'translation'}",
            "whu.figure_frames=2",
        ],
        output_dir=tmp / "run",
    )
    metrics, _ = evaluate(cfg)
    return metrics, tmp / "run"


def test_generalization_per_group(whu_run):
    metrics, out = whu_run
    saved = json.loads((out / "metrics.json").read_text())
    rot = {k[len("whu/rotation/") :]: v for k, v in saved.items() if k.startswith("whu/rotation/")}
    tra = {
        k[len("whu/translation/") :]: v
        for k, v in saved.items()
        if k.startswith("whu/translation/")
    }
    print("rotation", {k: round(v, 4) for k, v in rot.items() if v is not None})
    print("translation", {k: round(v, 4) for k, v in tra.items() if v is not None})
    # rotation-dominant: the gyroscope explains the distortion; the corrected image is closer to GS
    assert rot["gyro/epe"] < 0.1 * rot["epe_input"]
    assert rot["quality/psnr"] > rot["quality/psnr_input"] + 2.0
    assert rot["quality/ssim"] > rot["quality/ssim_input"]
    # pure translation: no rotation to integrate, no correction
    assert tra["gyro/epe"] > 0.9 * tra["epe_input"]
    md = (out / "results.md").read_text()
    assert "## rotation (seq01)" in md and "## translation (seq01)" in md
    assert "| RS input |" in md and "| corrected |" in md
    for group in ("rotation", "translation"):
        fig = cv2.imread(str(out / f"fig8_{group}_seq01.png"))
        assert fig is not None and fig.shape == (2 * 128 + 4, 2 * 160 + 4, 3)
    assert metrics["whu/rotation/gyro/epe"] == pytest.approx(rot["gyro/epe"])
