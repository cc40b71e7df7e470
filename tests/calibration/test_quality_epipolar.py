"""The epipolar residual of ``quality=true`` (src/calibration/quality.py): exact two-view geometry
gives ~0, moving points are left out, a rolling shutter raises it; and on simulated recordings
with translation it orders five readouts as the true EPE does."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from src.calibration.quality import epipolar_residual
from src.correct import correct
from src.sim import record_dataset
from tests.conftest import compose_config

FOCAL = 300.0


def _views(rng: np.random.Generator, n: int = 300, readout_rate: float = 0.0):
    """Rays of ``n`` static points seen from two poses (rotation + translation); the second view
    rolls: each point's pose is moved on by ``readout_rate`` times its image row (normalised)."""
    X = rng.uniform([-3.0, -2.0, 3.0], [3.0, 2.0, 12.0], (n, 3))
    w, t = np.array([0.02, -0.03, 0.01]), np.array([0.25, 0.05, 0.4])
    a = X / np.linalg.norm(X, axis=1, keepdims=True)
    Y = X @ cv2.Rodrigues(w)[0].T + t
    row = Y[:, 1] / Y[:, 2]  # the point's row in the second view (normalised)
    b = np.empty_like(Y)
    for i in range(n):  # per point: the pose of its row
        s = 1.0 + readout_rate * row[i]
        b[i] = X[i] @ cv2.Rodrigues(w * s)[0].T + t * s
    return a, b / np.linalg.norm(b, axis=1, keepdims=True)


def test_epipolar_residual_is_zero_for_two_views_and_ignores_movers():
    rng = np.random.default_rng(0)
    a, b = _views(rng)
    assert epipolar_residual(a, b, FOCAL) < 1e-3
    # 20 % of the points move on their own (a bus): outliers of the fit, not in the median
    movers = rng.random(len(a)) < 0.2
    b2 = b.copy()
    b2[movers] += rng.normal(0.0, 0.03, (int(movers.sum()), 3))
    assert epipolar_residual(a, b2, FOCAL) < 0.05
    assert epipolar_residual(a[:7], b[:7], FOCAL) != epipolar_residual(a[:7], b[:7], FOCAL)  # NaN


def test_epipolar_residual_grows_with_the_rolling_shutter():
    rng = np.random.default_rng(1)
    res = [epipolar_residual(*_views(rng, readout_rate=r), FOCAL) for r in (0.0, 0.5, 2.0)]
    assert res[0] < 1e-3 < res[1] < res[2]


@pytest.mark.slow
def test_epipolar_gain_orders_readouts_as_the_true_epe(tmp_path: Path):
    """A handheld recording with 0.8 m/s of translation, 30 ms readout, corrected at 0, 0.5x, 1x,
    1.5x and 2x the true readout (~35 s on 2 cores): wherever the true corrected EPE of two
    readouts differs by more than 15 %, the epipolar gain orders them the same way, and the true
    readout's gain is the largest and measurable."""
    seq = record_dataset(
        tmp_path / "r", seqs=(1,), frames=16, seed=0, preset="handheld", raw_resolution=(320, 256),
        fmt="euroc", progress=False, readout_s=0.03,
        motion={"trans_speed_rms": 0.8, "rot_rate_rms": 1.5},
    )[0]  # fmt: skip
    epe, gain = {}, {}
    for f in (0.0, 0.5, 1.0, 1.5, 2.0):
        cfg = compose_config(
            "correct",
            [f"input={seq}", f"out_dir={tmp_path / str(f)}", "method=gyro", "progress=false",
             "extras.print_config=false", "score=true", "quality=true", "timing=stated",
             f"readout_s={max(f * 0.03, 1e-9)}"],
            output_dir=tmp_path / f"hydra_{f}",
        )  # fmt: skip
        s = correct(cfg)
        epe[f] = s["score"]["epe_corrected"]
        gain[f] = s["quality"]["epipolar_residual_gain"]
    keys = list(epe)
    for i, x in enumerate(keys):
        for y in keys[i + 1 :]:
            if abs(epe[x] - epe[y]) > 0.15 * max(epe[x], epe[y]):
                assert (epe[x] < epe[y]) == (gain[x]["median"] > gain[y]["median"]), (x, y)
    assert max(gain, key=lambda f: gain[f]["median"]) == 1.0
    assert gain[1.0]["verdict"] == "measurable" and gain[1.0]["ci95"][0] > 0
