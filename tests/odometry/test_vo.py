"""The downstream odometry check on short simulated sequences (RS, corrected and GS1 images)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from src.odometry.evaluate import ate_sim3, gt_poses_from_table, relative_poses, vo_comparison
from tests.conftest import compose_config
from tests.evaluation.sim_data import simulated_sequence

MOTION = {"rot_rate_rms": 0.8, "trans_speed_rms": 0.8}  # enough parallax for two-view geometry
# rotation-dominant (the handheld preset's 2.6 rad/s), with the parallax two-view geometry needs
ROTATION_DOMINANT = {"rot_rate_rms": 2.6, "trans_speed_rms": 0.8}


def _K(seq) -> np.ndarray:
    fx, fy, cx, cy = seq.intrinsics
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])


def test_ate_sim3_is_invariant_to_similarity():
    rng = np.random.default_rng(0)
    gt = np.tile(np.eye(4), (6, 1, 1))
    gt[:, :3, 3] = np.cumsum(rng.normal(0, 0.1, (6, 3)), axis=0)
    S = np.eye(4)
    S[:3, :3] = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    S[:3, 3] = [1.0, 2.0, 3.0]
    est = S @ gt
    est[:, :3, 3] = 2.5 * est[:, :3, 3]  # and a scale
    r = ate_sim3(est, gt)
    assert r["rmse"] < 1e-9 and r["scale"] == pytest.approx(0.4) and r["sim3"] == 1.0
    rel = relative_poses(gt)
    np.testing.assert_allclose(gt[:-1] @ rel, gt[1:], atol=1e-12)


def test_eval_odometry_on_simulated_sequence(tmp_path):
    """src.eval with the gyro reference as the correcting method, odometry + DSO export on: on a
    rotation-dominant sequence the corrected images give better VO rotations than the RS ones
    (the paper's claim; measured seeds 0 / 1: mean error 1.64 / 1.81 deg on RS, 0.71 / 0.66 deg
    corrected, 0.64 / 0.90 deg on GS1)."""
    from src.eval import evaluate

    seq = simulated_sequence(tmp_path / "sim", frames=16, motion=ROTATION_DOMINANT)
    cfg = compose_config(
        "eval",
        [
            "data=tumrs",
            f"data.root={tmp_path / 'sim' / 'processed'}",
            "data.test_seqs=[1]",
            "data.num_workers=0",
            "references=[gyro]",
            "depth=gt",
            "odometry.frames=null",
        ],
        output_dir=tmp_path / "eval",
    )
    metrics, _ = evaluate(cfg)
    odo = json.loads((tmp_path / "eval" / "odometry.json").read_text())
    print({k: {m: round(v, 4) for m, v in odo[k].items()} for k in ("rs", "corrected", "gs1")})
    for name in ("rs", "corrected", "gs1", "gs1_cv"):
        for key in ("ate_rmse", "rot_err_mean_deg", "rot_err_median_deg"):
            assert math.isfinite(odo[name][key]), (name, key)
        assert odo[name]["n_pairs"] == seq.n_frames - 1
        assert metrics[f"odometry/{name}/ate_rmse"] == odo[name]["ate_rmse"]
    assert odo["method"] == "gyro"
    # correcting the RS images removes most of the VO's rotation error
    assert odo["corrected"]["rot_err_mean_deg"] < 0.6 * odo["rs"]["rot_err_mean_deg"]
    assert odo["corrected"]["rot_err_median_deg"] < 0.6 * odo["rs"]["rot_err_median_deg"]
    assert odo["rs"]["rot_err_mean_deg"] > 1.0  # the RS distortion hurts the VO
    # GS1 images: the trajectory is recovered (rotations to a fraction of a degree)
    assert odo["gs1"]["rot_err_median_deg"] < 0.6
    assert odo["gs1"]["ate_rmse"] < 0.2 * odo["gs1"]["path_length"]
    assert "| gs1 |" in (tmp_path / "eval" / "odometry.md").read_text()
    dso = tmp_path / "eval" / "dso" / "seq01"
    assert len(list((dso / "images").glob("*.png"))) == seq.n_frames
    assert len((dso / "times.txt").read_text().splitlines()) == seq.n_frames


@pytest.mark.slow
def test_vo_recovers_trajectory_from_gs1(tmp_path):
    seq = simulated_sequence(
        tmp_path,
        frames=24,
        raw_resolution=(640, 512),
        resolution=(320, 256),
        seed=1,
        motion=MOTION,
    )
    n = seq.n_frames
    gt = gt_poses_from_table(seq.pose_w_cam1)
    inputs = {"rs": [seq.image(i) for i in range(n)], "gs1": [seq.image_gs(i) for i in range(n)]}
    res = vo_comparison(inputs, _K(seq), gt)
    print({k: {m: round(v, 4) for m, v in r.items()} for k, r in res.items()})
    gs1, rs = res["gs1"], res["rs"]
    assert gs1["pairs_ok"] == n - 1
    assert gs1["ate_rmse"] < 0.08 * gs1["path_length"]
    assert gs1["rot_err_median_deg"] < 0.4
    assert rs["rot_err_median_deg"] > 1.5 * gs1["rot_err_median_deg"]  # RS distortion hurts
