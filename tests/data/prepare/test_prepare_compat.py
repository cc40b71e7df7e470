"""The authors' processed layout, written by hand from docs/formats.md (not by this
pipeline), reads exactly like the pipeline's output through the project's processed reader."""

from __future__ import annotations

import cv2
import numpy as np

from src.data.processed import find_processed_sequences, open_processed_sequence

N, H, W = 3, 16, 20


def write_authors_layout(root):
    """One sequence as the authors' scripts store it: unpadded ``seq2``, float64 arrays, int32
    LUT, comma-separated pose table with no header."""
    rng = np.random.default_rng(0)
    cam = root / "seq2" / "cam1"
    for sub in ("images", "images_gs", "depth", "flows_rs2gs"):
        (cam / sub).mkdir(parents=True)
    data = {
        "images": rng.integers(0, 256, (N, H, W), dtype=np.uint8),
        "images_gs": rng.integers(0, 256, (N, H, W), dtype=np.uint8),
        "depth": rng.uniform(0.5, 5, (N, H, W)),
        "flows_rs2gs": rng.normal(0, 3, (N, H, W, 2)).astype(np.float32),
    }
    data["depth"][:, 0, :3] = np.nan
    data["flows_rs2gs"][:, 0, :3] = np.nan
    for i in range(N):
        cv2.imwrite(str(cam / "images" / f"{i}.png"), data["images"][i])
        cv2.imwrite(str(cam / "images_gs" / f"{i}.png"), data["images_gs"][i])
        np.save(cam / "depth" / f"{i}.npy", data["depth"][i])
        np.save(cam / "flows_rs2gs" / f"{i}.npy", data["flows_rs2gs"][i])
    data["pose"] = rng.normal(0, 0.01, (N, H, 6))
    data["imu"] = rng.normal(0, 1, (N, H, 6))
    data["camera"] = np.array([185.0, 185.0, 160.0, 128.0, -0.109])
    data["lut"] = np.clip(np.arange(H)[:, None] + rng.integers(-1, 2, (H, W)), 0, H - 1).astype(
        np.int32
    )
    np.save(cam / "pose_cam1_v1.npy", data["pose"])
    np.save(cam / "imu_cam1_v1.npy", data["imu"])
    np.save(cam / "camera.npy", data["camera"])
    np.save(cam / "v1_lut.npy", data["lut"])
    q = rng.normal(size=(N, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    table = np.column_stack([np.arange(N) + 4, rng.normal(size=(N, 3)), q])
    np.savetxt(cam / "pose_w_cam1.txt", table, delimiter=",", fmt=["%d"] + ["%.9f"] * 7)
    data["table"] = table
    return data


def check_reads(seq, data, n=N, h=H, w=W):
    assert seq.n_frames == n and (seq.height, seq.width) == (h, w)
    np.testing.assert_allclose(seq.camera, data["camera"])
    np.testing.assert_allclose(seq.intrinsics, data["camera"][:4])
    np.testing.assert_array_equal(seq.lut, data["lut"])
    assert seq.lut.dtype == np.int64
    np.testing.assert_allclose(seq.row_poses, data["pose"], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(seq.row_imu, data["imu"], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(seq.pose_w_cam1, data["table"], atol=1e-9)
    for i in range(n):
        np.testing.assert_array_equal(seq.image(i), data["images"][i])
        np.testing.assert_array_equal(seq.image_gs(i), data["images_gs"][i])
        np.testing.assert_allclose(seq.depth(i), data["depth"][i], rtol=1e-6, equal_nan=True)
        np.testing.assert_allclose(seq.flow(i), data["flows_rs2gs"][i], equal_nan=True)
        assert seq.depth(i).dtype == np.float32 and seq.flow(i).dtype == np.float32


def test_authors_layout_reads_like_ours(tmp_path, sim_processed):
    data = write_authors_layout(tmp_path)
    found = find_processed_sequences(tmp_path)
    assert list(found) == [2]
    check_reads(open_processed_sequence(found[2]), data)

    # the pipeline's output through the same reader, compared with its files
    cam = sim_processed / "seq01" / "cam1"
    ours = open_processed_sequence(find_processed_sequences(sim_processed)[1])
    n = ours.n_frames
    ours_data = {
        "images": [
            cv2.imread(str(cam / "images" / f"{i}.png"), cv2.IMREAD_UNCHANGED) for i in range(n)
        ],
        "images_gs": [
            cv2.imread(str(cam / "images_gs" / f"{i}.png"), cv2.IMREAD_UNCHANGED) for i in range(n)
        ],
        "depth": [np.load(cam / "depth" / f"{i}.npy") for i in range(n)],
        "flows_rs2gs": [np.load(cam / "flows_rs2gs" / f"{i}.npy") for i in range(n)],
        "pose": np.load(cam / "pose_cam1_v1.npy"),
        "imu": np.load(cam / "imu_cam1_v1.npy"),
        "camera": np.load(cam / "camera.npy"),
        "lut": np.load(cam / "v1_lut.npy"),
        "table": np.loadtxt(cam / "pose_w_cam1.txt", delimiter=","),
    }
    check_reads(ours, ours_data, n, *ours_data["lut"].shape)
