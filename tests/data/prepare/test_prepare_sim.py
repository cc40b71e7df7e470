"""Each step on a small simulated sequence, against the simulator's truth API (src.sim.truth)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from scipy.spatial.transform import Rotation
from torchmetrics.functional.image import (
    peak_signal_noise_ratio,
    structural_similarity_index_measure,
)

from src.data.rectify import build_rectification
from src.data.tumrs import read_sequence
from src.evaluation.verify import IMAGE_MARGIN, TARGETS, verify_sequence
from src.prepare import prepare
from src.sim import SimTruth
from src.sim.renderer import Renderer
from src.sim.textures import texture_bank
from src.sim.truth import truth_gs1_image
from src.utils.utils import PROJECT_ROOT

SIZE = (320, 256)


@pytest.fixture(scope="module")
def seq(sim_raw, sim_processed):
    seq_dir = sim_raw / "dataset-seq1"
    raw = read_sequence(seq_dir)
    truth = SimTruth.load(seq_dir)
    rect = build_rectification(raw.calib, SIZE)
    return raw, truth, rect, sim_processed / "seq01" / "cam1"


def row_times(raw, frame):
    """Hand-derived: the simulator keeps the TUM sensor's readout (1024 rows x 29.4737 us) at its
    256 raw rows, and the 256 processed rows are those raw rows (row v at v * (255 / 255) raw
    row delays after the frame time)."""
    assert raw.calib.cam1.resolution[1] == SIZE[1] == 256
    dt = 1024 * 29.4737e-6 / 256
    return raw.frame_ns[frame] * 1e-9 + np.arange(SIZE[1]) * dt


def test_layout_matches_the_spec(seq):
    raw, _, _, cam = seq
    n = len(raw.frame_ns)
    w, h = SIZE
    for kind, ext in [
        ("images", "png"),
        ("images_gs", "png"),
        ("depth", "npy"),
        ("flows_rs2gs", "npy"),
        ("flows_rs2gs_cv", "npy"),
    ]:
        assert sorted(p.name for p in (cam / kind).iterdir()) == sorted(
            f"{i}.{ext}" for i in range(n)
        )
    assert cv2.imread(str(cam / "images" / "0.png"), cv2.IMREAD_UNCHANGED).shape == (h, w)
    assert np.load(cam / "depth" / "0.npy").shape == (h, w)
    flow = np.load(cam / "flows_rs2gs" / "0.npy")
    assert flow.shape == (h, w, 2) and flow.dtype == np.float32
    assert np.load(cam / "pose_cam1_v1.npy").shape == (n, h, 6)
    assert np.load(cam / "imu_cam1_v1.npy").shape == (n, h, 6)
    assert np.load(cam / "camera.npy").shape == (5,)
    lut = np.load(cam / "v1_lut.npy")
    assert lut.shape == (h, w) and lut.dtype.kind == "i" and lut.min() >= 0 and lut.max() < h
    table = np.loadtxt(cam / "pose_w_cam1.txt", delimiter=",")
    assert table.shape == (n, 8)
    np.testing.assert_array_equal(table[:, 0], np.arange(n))
    np.testing.assert_allclose(np.linalg.norm(table[:, 4:], axis=1), 1.0, atol=1e-8)
    summary = json.loads((cam / "prepare_summary.json").read_text())
    assert summary["frames_read"] == n and summary["frames_kept"] == n and summary["dropped"] == {}


def test_row_poses_against_truth(seq):
    """Step 2: T_v = T(row 0)^-1 T(row v) of the rectified cam1, vs the true trajectory."""
    raw, truth, rect, cam = seq
    poses = np.load(cam / "pose_cam1_v1.npy").astype(np.float64)
    table = np.loadtxt(cam / "pose_w_cam1.txt", delimiter=",")
    R4 = np.eye(4)
    R4[:3, :3] = rect.R_rect_cam1
    for i in range(len(raw.frame_ns)):
        T = truth.T_world_cam("cam1", row_times(raw, i)) @ R4.T  # T_world_cam1rect per row
        rel = np.linalg.inv(T[0]) @ T
        rot_err = (
            Rotation.from_rotvec(poses[i, :, 3:]) * Rotation.from_matrix(rel[:, :3, :3]).inv()
        ).magnitude()
        motion = Rotation.from_matrix(rel[-1, :3, :3]).magnitude()
        assert motion > 0.01  # handheld: a few 1e-2 rad per readout
        assert rot_err.max() < 2e-3, (rot_err.max(), motion)
        assert np.abs(poses[i, :, :3] - rel[:, :3, 3]).max() < 2e-3
        np.testing.assert_allclose(poses[i, 0], 0.0, atol=1e-6)
        # first-row world pose of the rectified cam1
        np.testing.assert_allclose(table[i, 1:4], T[0, :3, 3], atol=3e-3)
        q_err = Rotation.from_quat(table[i, 4:]) * Rotation.from_matrix(T[0, :3, :3]).inv()
        assert q_err.magnitude() < 5e-3


def test_row_imu_against_truth(seq):
    """Step 3: the rotated, interpolated IMU equals the true rate / specific force plus the true
    bias, up to the sensor noise."""
    raw, truth, rect, cam = seq
    imu = np.load(cam / "imu_cam1_v1.npy").astype(np.float64)
    R = rect.R_rect_cam1 @ raw.calib.cam1.T_cam_imu[:3, :3]
    for i in range(len(raw.frame_ns)):
        t = row_times(raw, i)
        bg, ba = truth.bias(t)
        gyro = (truth.angular_velocity(t) + bg) @ R.T
        acc = (truth.specific_force(t) + ba) @ R.T
        # per-sample noise 1.7e-3 rad/s and 0.025 m/s^2 (BMI160 at 200 Hz); the signal changes
        # between samples, so linear interpolation adds a little
        assert np.abs(imu[i, :, :3] - gyro).mean() < 6e-3
        assert np.abs(imu[i, :, 3:] - acc).mean() < 0.06
        assert np.linalg.norm(acc, axis=1).mean() > 9.0  # gravity is in


def test_depth_flow_and_images_against_truth(seq, sim_raw, sim_processed):
    """Steps 4-7 via the verification: depth, GS1 flow, pixels with truth, GS1 image, each at
    the verification's target."""
    report = verify_sequence(sim_raw / "dataset-seq1", sim_processed / "seq01", image_frames=1)
    assert report["frames"] == 5
    assert report["depth_rel_error_median"] <= TARGETS["depth_rel_error_median"][1]
    assert report["gs1_flow_error_mean_px"] <= TARGETS["gs1_flow_error_mean_px"][1] == 0.1
    assert report["gt_pixel_share"] >= TARGETS["gt_pixel_share"][1]
    # the motion is the paper's size: several pixels of RS distortion
    assert 3.0 < report["table1_input_epe_exact_px"] < 12.0
    assert report["images"]["psnr_gs1"] > 28.0
    assert report["images"]["psnr_gs1"] > report["images"]["psnr_rs_input"] + 10
    assert report["images"]["ssim_gs1"] > 0.9
    # the image metrics are the evaluation's (torchmetrics), so verify and eval numbers compare
    raw, truth, rect, cam = seq
    renderer = Renderer(truth.scene, texture_bank(), truth.rig.cam1)
    gt = truth_gs1_image(truth, rect, renderer, int(raw.frame_ns[0]))
    ours = cv2.imread(str(cam / "images_gs" / "0.png"), cv2.IMREAD_GRAYSCALE)
    m = (slice(IMAGE_MARGIN, -IMAGE_MARGIN),) * 2
    t = torch.from_numpy(gt[m])[None] / 255.0
    p = torch.from_numpy(ours[m])[None] / 255.0
    ssim = structural_similarity_index_measure(p[None], t[None], data_range=1.0)
    psnr = peak_signal_noise_ratio(p, t, data_range=1.0)
    assert report["images"]["ssim_gs1"] == pytest.approx(float(ssim), abs=1e-5)
    assert report["images"]["psnr_gs1"] == pytest.approx(float(psnr), abs=1e-3)


def test_constant_velocity_variant(seq):
    """Step 8: CV flow equals the GS1 flow where the CV pose equals the true one (the first and
    last scan line), and differs in between."""
    cam = seq[3]
    lut = np.load(cam / "v1_lut.npy")
    flow = np.load(cam / "flows_rs2gs" / "2.npy")
    cv = np.load(cam / "flows_rs2gs_cv" / "2.npy")
    both = np.isfinite(flow).all(-1)
    assert np.array_equal(both, np.isfinite(cv).all(-1))
    ends = both & ((lut == 0) | (lut == SIZE[1] - 1))
    mid = both & (lut == SIZE[1] // 2)
    assert ends.sum() > 10 and mid.sum() > 100
    np.testing.assert_allclose(cv[ends], flow[ends], atol=1e-4)
    assert np.abs(cv[mid] - flow[mid]).max() > 1e-3


def test_verify_command_writes_the_report(sim_raw, sim_processed):
    """``python -m src.prepare ... verify=true`` (the task function with a composed config)."""
    with initialize_config_dir(config_dir=str(PROJECT_ROOT / "conf"), version_base="1.3"):
        cfg = compose(
            config_name="prepare",
            return_hydra_config=True,
            overrides=[
                f"raw_dir={sim_raw}",
                f"out_dir={sim_processed}",
                "resolution=[320,256]",
                "verify=true",
                "verify_image_frames=0",
                "progress=false",
                "extras.print_config=false",
            ],
        )
    from hydra.core.hydra_config import HydraConfig

    HydraConfig.instance().set_config(cfg)
    result = prepare(cfg)
    assert result["summaries"][1]["frames_resumed"] == 5  # nothing redone
    assert result["verify"][1]["gt_pixel_share"] > 0.6
    md = (sim_processed / "verify_report.md").read_text()
    assert "GS1-flow error vs exact, mean (px)" in md and "seq01" in md
    data = json.loads((sim_processed / "verify_report.json").read_text())
    assert data["seq01"]["frames"] == 5 and data["seq01"]["resolution"] == [320, 256]
    # the targets are the paper's size's: a report at another size says so
    from src.evaluation.verify import report_markdown

    assert "The targets are set for" not in md
    small = {1: {**result["verify"][1], "resolution": [160, 128]}}
    note = report_markdown(small).splitlines()[-1]
    assert note.startswith("The targets are set for 320 x 256 images; these are 160 x 128.")
