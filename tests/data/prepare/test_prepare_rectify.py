"""Step 1 (rectification) with the real TUM-RS calibration of the spec, checked against OpenCV's
point functions (projectPoints / undistortPoints), independent of the map the step builds."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from src.data.rectify import build_rectification, scale_intrinsics
from src.formats.sensor import CameraCalib, RigCalib

# the real TUM-RS calibration (docs/formats.md)
K0 = [743.4286936207343, 743.5545205462922, 618.7186883884866, 506.7275058699658]
D0 = [0.023584346301328347, -0.006764098468377487, 0.010259071387776937, -0.0037561745737771414]
K1 = [739.1654756101043, 739.1438452683457, 625.826167006398, 517.3370973594253]
D1 = [0.019327620961435945, 0.006784242994724914, -0.008658628531456217, 0.0051893686731546585]
T_C1_C0 = np.array(
    [
        [0.9999898230675194, -0.0032149094951349666, 0.003165141123167508, -0.10923281531657063],
        [0.0032300187644357624, 0.9999833583589267, -0.0047801656858271774, -0.0005117044964461212],
        [-0.003149720649973306, 0.004790340503623662, 0.9999835658138021, 0.00010164421140626545],
        [0, 0, 0, 1],
    ]
)
RAW = (1280, 1024)
SIZE = (320, 256)


def tum_calib() -> RigCalib:
    eye = np.eye(4)
    cam0 = CameraCalib(np.array(K0), np.array(D0), RAW, eye)
    cam1 = CameraCalib(np.array(K1), np.array(D1), RAW, np.linalg.inv(T_C1_C0))
    return RigCalib(cam0=cam0, cam1=cam1, T_cn_cnm1=T_C1_C0)


def kmat(k):
    return np.array([[k[0], 0, k[2]], [0, k[1], k[3]], [0, 0, 1.0]])


@pytest.fixture(scope="module")
def rect():
    return build_rectification(tum_calib(), SIZE)


def rectified_points(X_cam, K_raw, D, R_rect, P):
    """Raw-pixel projection (OpenCV fisheye), scaled to SIZE, then undistorted+rectified."""
    uv_raw, _ = cv2.fisheye.projectPoints(
        X_cam[:, None, :], np.zeros(3), np.zeros(3), kmat(K_raw), np.array(D)
    )
    k_s = scale_intrinsics(np.array(K_raw), RAW, SIZE)
    uv_s = (uv_raw[:, 0] + 0.5) * (SIZE[0] / RAW[0]) - 0.5
    rect = cv2.fisheye.undistortPoints(
        uv_s[:, None, :],
        kmat(k_s),
        np.array(D),
        R=R_rect,
        P=P,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12),
    )
    return rect[:, 0], uv_raw[:, 0]


def test_epipolar_rows_and_disparity(rect):
    rng = np.random.default_rng(0)
    z = rng.uniform(1.0, 10.0, 200)
    xy = rng.uniform(-0.5, 0.5, (200, 2)) * z[:, None]
    X0 = np.column_stack([xy, z])
    X1 = X0 @ T_C1_C0[:3, :3].T + T_C1_C0[:3, 3]
    r0, _ = rectified_points(X0, K0, D0, rect.R_rect_cam0, rect.P_cam0)
    r1, _ = rectified_points(X1, K1, D1, rect.R_rect_cam1, rect.P_cam1)
    # same row in both rectified images
    np.testing.assert_allclose(r0[:, 1], r1[:, 1], atol=1e-6)
    # disparity u0 - u1 = fx * baseline / z (z in the rectified cam0 frame)
    z_rect = (X0 @ rect.R_rect_cam0.T)[:, 2]
    fx, tx = rect.camera[0], rect.camera[4]
    np.testing.assert_allclose(r0[:, 0] - r1[:, 0], fx * (-tx) / z_rect, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(-tx, np.linalg.norm(T_C1_C0[:3, 3]), rtol=1e-9)
    # the rig transform between the rectified frames is a pure x translation of -tx
    np.testing.assert_allclose(rect.T_cam0rect_cam1rect[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rect.T_cam0rect_cam1rect[:3, 3], [-tx, 0, 0], atol=1e-12)


def test_camera_vector(rect):
    cam = rect.camera
    assert cam.shape == (5,)
    np.testing.assert_allclose(
        cam[:4], [rect.P_cam1[0, 0], rect.P_cam1[1, 1], rect.P_cam1[0, 2], rect.P_cam1[1, 2]]
    )
    assert cam[4] == pytest.approx(rect.P_cam1[0, 3] / rect.P_cam1[0, 0])
    np.testing.assert_allclose(rect.intrinsics_cam0, cam[:4])  # CALIB_ZERO_DISPARITY


@pytest.mark.parametrize("cam", [0, 1])
def test_maps_match_projectpoints(rect, cam):
    """Every rectified pixel reads the resized-raw position OpenCV's projectPoints gives its ray."""
    K, D = (K0, D0) if cam == 0 else (K1, D1)
    R = rect.R_rect_cam0 if cam == 0 else rect.R_rect_cam1
    P = rect.P_cam0 if cam == 0 else rect.P_cam1
    m = rect.map_cam0 if cam == 0 else rect.map_cam1
    w, h = SIZE
    v, u = np.mgrid[0:h:7, 0:w:7]
    ray_rect = np.stack(
        [(u - P[0, 2]) / P[0, 0], (v - P[1, 2]) / P[1, 1], np.ones_like(u, float)], -1
    )
    ray = ray_rect.reshape(-1, 3) @ R  # R^T applied to each ray
    k_s = scale_intrinsics(np.array(K), RAW, SIZE)
    uv, _ = cv2.fisheye.projectPoints(
        ray[:, None, :], np.zeros(3), np.zeros(3), kmat(k_s), np.array(D)
    )
    np.testing.assert_allclose(m[v, u].reshape(-1, 2), uv[:, 0], atol=2e-3)


def test_lut_is_raw_scan_line(rect):
    w, h = SIZE
    v, u = np.mgrid[0:h, 0:w]
    P, R = rect.P_cam1, rect.R_rect_cam1
    ray_rect = np.stack([(u - P[0, 2]) / P[0, 0], (v - P[1, 2]) / P[1, 1], np.ones((h, w))], -1)
    ray = ray_rect.reshape(-1, 3) @ R
    uv_raw, _ = cv2.fisheye.projectPoints(
        ray[:, None, :], np.zeros(3), np.zeros(3), kmat(K1), np.array(D1)
    )
    raw_row = uv_raw[:, 0, 1].reshape(h, w)
    expect = np.clip(np.rint(raw_row * (h - 1) / (RAW[1] - 1)), 0, h - 1)
    assert rect.lut.dtype == np.int64 and rect.lut.shape == (h, w)
    # rounding may flip where the exact value sits on a .5 boundary
    assert np.mean(rect.lut == expect) > 0.999
    assert np.abs(rect.lut - expect).max() <= 1
    np.testing.assert_allclose(rect.raw_row_cam1, raw_row, atol=0.02)
    # lens distortion bends the scan lines: the LUT is not the identity
    assert np.abs(rect.lut - v).max() >= 5


def test_rectify_image_and_errors(rect):
    img = np.full((RAW[1], RAW[0]), 200, np.uint8)
    out = rect.rectify(img, 1)
    assert out.shape == (SIZE[1], SIZE[0]) and out.dtype == np.uint8
    inner = out[rect.valid_cam1]
    assert np.mean(inner == 200) > 0.99
    with pytest.raises(ValueError, match=r"shape \(1024, 1280\)"):
        rect.rectify(np.zeros((10, 10), np.uint8), 0)
    with pytest.raises(ValueError, match="cam must be 0 or 1"):
        rect.rectify(img, 2)


def test_bad_calibration():
    calib = tum_calib()
    other = CameraCalib(np.array(K1), np.array(D1), (640, 512), np.eye(4))
    with pytest.raises(ValueError, match="share one resolution"):
        build_rectification(RigCalib(calib.cam0, other, T_C1_C0), SIZE)
    with pytest.raises(ValueError, match="size must be"):
        build_rectification(calib, (1, 256))
