"""Truth API against independent computations (NumPy plane intersection, OpenCV fisheye)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from src.sim import SimTruth


def _brute_force_cast(scene, o: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Nearest hit over every face plane of every box (a different algorithm from the slabs)."""
    best = np.full(len(d), np.inf)
    for box in scene.boxes:
        R, c, h = box.rotation, box.center, box.half
        ol, dl = (o - c) @ R, d @ R
        for a in range(3):
            for s in (-1.0, 1.0):
                with np.errstate(divide="ignore", invalid="ignore"):
                    t = (s * h[a] - ol[:, a]) / dl[:, a]
                p = ol + t[:, None] * dl
                others = [b for b in range(3) if b != a]
                inside = np.all(np.abs(p[:, others]) <= h[others] + 1e-12, axis=1)
                ok = inside & (t > 1e-9)
                best = np.where(ok & (t < best), t, best)
    return best


def test_cast_matches_brute_force(tiny_recording: Path):
    truth = SimTruth.load(tiny_recording / "dataset-seq1")
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = truth.T_world_imu(truth.frame_ns[:1])[0, :3, 3]
    got = truth.cast(o, d)
    np.testing.assert_allclose(got, _brute_force_cast(truth.scene, np.broadcast_to(o, d.shape), d),
                               rtol=1e-12, atol=1e-12)  # fmt: skip
    # per-ray origins, non-unit directions
    o2 = o + rng.uniform(-0.05, 0.05, size=d.shape)
    got2 = truth.cast(o2, 3.0 * d)
    np.testing.assert_allclose(got2, _brute_force_cast(truth.scene, o2, d), rtol=1e-12, atol=1e-12)
    assert got.min() > 0.3 and got.max() < 12.0


def test_depth_cam_and_flow_against_opencv(tiny_recording: Path):
    truth = SimTruth.load(tiny_recording / "dataset-seq1")
    cam = truth.rig.cam1
    fx, fy, cx, cy = cam.intrinsics
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
    D = cam.distortion.reshape(4, 1)
    ns = int(truth.frame_ns[2])
    rng = np.random.default_rng(1)
    uv = np.stack([rng.uniform(0, 159, 300), rng.integers(0, 128, 300).astype(float)], -1)
    xy = cv2.fisheye.undistortPoints(uv[:, None, :], K, D)[:, 0, :]
    rays = np.concatenate([xy, np.ones((len(xy), 1))], 1)
    rows = uv[:, 1].astype(int)
    t_rows = truth.row_times(ns)[rows]
    z = truth.depth_cam("cam1", t_rows, rays)
    assert np.all(z > 0.3) and np.all(z < 10)
    # the 3-D point is on a primitive's surface
    T = truth.T_world_cam("cam1", t_rows)
    X = np.einsum("nij,nj->ni", T[:, :3, :3], rays * z[:, None]) + T[:, :3, 3]
    on_surface = np.zeros(len(X), dtype=bool)
    for box in truth.scene.boxes:
        q = np.abs((X - box.center) @ box.rotation) / box.half
        on_surface |= np.abs(q.max(axis=1) - 1.0) < 1e-9
    assert on_surface.all()
    # RS -> GS1 flow: project the point into cam1 at row 0's pose with OpenCV
    T0 = truth.T_world_cam("cam1", truth.row_times(ns)[:1])[0]
    X0 = (X - T0[:3, 3]) @ T0[:3, :3]
    uv_gs = cv2.fisheye.projectPoints(X0[:, None, :], np.zeros(3), np.zeros(3), K, D)[0][:, 0]
    flow = truth.rs_gs1_flow(ns, uv)
    np.testing.assert_allclose(uv + flow, uv_gs, atol=1e-6)
    assert np.abs(flow[rows > 100]).max() > 0.1  # late rows moved


def test_depth_cam_time_argument_forms(tiny_recording: Path):
    truth = SimTruth.load(tiny_recording / "dataset-seq1")
    rays = np.array([[0.0, 0.0, 1.0], [0.1, -0.2, 1.0]])
    ns = truth.frame_ns[0]
    a = truth.depth_cam("cam0", ns, rays)  # int ns scalar
    b = truth.depth_cam("cam0", np.array([ns, ns]), rays)
    c = truth.depth_cam("cam0", ns * 1e-9, rays)  # float seconds
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a, c, rtol=1e-6)
    with pytest.raises(ValueError, match="cam must be one of"):
        truth.depth_cam("cam2", ns, rays)
    with pytest.raises(ValueError, match="one per ray"):
        truth.depth_cam("cam0", np.array([ns, ns, ns]), rays)


def test_camera_poses_follow_the_rig(tiny_recording: Path):
    truth = SimTruth.load(tiny_recording / "dataset-seq1")
    t = truth.frame_ns
    T0, T1 = truth.T_world_cam("cam0", t), truth.T_world_cam("cam1", t)
    # T_cn_cnm1 = T_cam1_world @ T_world_cam0 (maps cam0 points into cam1)
    rel = np.linalg.inv(T1) @ T0
    np.testing.assert_allclose(rel, np.broadcast_to(truth.rig.T_cn_cnm1, rel.shape), atol=1e-9)
    Ti = truth.T_world_imu(t)
    np.testing.assert_allclose(Ti @ np.linalg.inv(truth.rig.cam0.T_cam_imu), T0, atol=1e-12)


def test_input_epe_of_handheld_is_in_the_papers_range(tiny_recording: Path):
    truth = SimTruth.load(tiny_recording / "dataset-seq1")
    epe = truth.input_epe(stride=8)
    assert 2.0 < epe < 12.0


def test_truth_frame_to_a_reference_time_against_opencv(tiny_recording: Path):
    """truth_frame(..., ref_ns): the flow of an undistorted pinhole view of cam1 to the GS image
    at another instant (the score of src.correct); the hit points projected with OpenCV."""
    from src.data.undistort import build_undistortion
    from src.formats.recording import camera_from_calib
    from src.sim.truth import truth_frame

    truth = SimTruth.load(tiny_recording / "dataset-seq1")
    cam = camera_from_calib(truth.rig.cam1, truth.row_delay_s, Path("rig.json"), "truth")
    und = build_undistortion(cam, (120, 96))

    class View:  # the RectifiedCam1 of an undistortion (no rotation)
        size, intrinsics, raw_row_cam1 = und.size, und.intrinsics, und.raw_row
        R_rect_cam1 = np.eye(3)

    ns = int(truth.frame_ns[1])
    ref = ns + 7_000_000  # 7 ms after row 0
    depth, flow = truth_frame(truth, View, ns, ref_ns=ref)
    _, flow_gs1 = truth_frame(truth, View, ns)
    np.testing.assert_array_equal(flow_gs1, truth_frame(truth, View, ns, ref_ns=ns)[1])
    rng = np.random.default_rng(2)
    v, u = rng.integers(0, 96, 200), rng.integers(0, 120, 200)
    fx, fy, cx, cy = und.intrinsics
    rays = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones(len(u))], -1)
    t = ns * 1e-9 + und.raw_row[v, u] * truth.row_delay_s
    z = truth.depth_cam("cam1", t, rays)
    np.testing.assert_allclose(depth[v, u], z, rtol=1e-4)  # rows on a 1/16 grid
    T = truth.T_world_cam("cam1", t)
    X = np.einsum("nij,nj->ni", T[:, :3, :3], rays * z[:, None]) + T[:, :3, 3]
    T_ref = truth.T_world_cam("cam1", np.array([ref]))[0]
    R_cw, t_cw = T_ref[:3, :3].T, -T_ref[:3, :3].T @ T_ref[:3, 3]
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
    uv, _ = cv2.projectPoints(X[:, None], cv2.Rodrigues(R_cw)[0], t_cw, K, np.zeros(4))
    np.testing.assert_allclose(np.stack([u, v], -1) + flow[v, u], uv[:, 0], atol=2e-3)
    assert np.abs(flow - flow_gs1).max() > 0.5  # 7 ms of motion moved the target
