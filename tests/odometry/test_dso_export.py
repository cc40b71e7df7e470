"""The DSO export layout, read back as DSO reads it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from src.odometry.dso_export import export_dso_sequence, read_dso_camera


def test_export_layout_and_intrinsics_both_formats(tmp_path):
    rng = np.random.default_rng(0)
    imgs = [rng.integers(0, 256, (8, 10), dtype=np.uint8) for _ in range(3)]
    k = np.array([9.5, 9.0, 4.5, 3.25])
    out = export_dso_sequence(
        tmp_path / "px", imgs, np.array([0.0, 0.05, 0.1]), k, (10, 8), np.full(3, 2.0)
    )
    assert sorted(p.name for p in (out / "images").iterdir()) == [
        "00000.png",
        "00001.png",
        "00002.png",
    ]
    np.testing.assert_array_equal(
        cv2.imread(str(out / "images" / "00001.png"), cv2.IMREAD_UNCHANGED), imgs[1]
    )
    times = (out / "times.txt").read_text().splitlines()
    assert times[1].split() == ["00001", "0.050000000", "2.000000"]
    lines = (out / "camera.txt").read_text().splitlines()
    assert lines == ["Pinhole 9.5 9 4.5 3.25 0", "10 8", "none", "10 8"]
    k_px, size, mode = read_dso_camera(out / "camera.txt")
    np.testing.assert_allclose(k_px, k)
    assert size == (10, 8) and mode == "none"
    rel = export_dso_sequence(tmp_path / "rel", imgs, np.zeros(3), k, (10, 8), relative=True)
    first = (rel / "camera.txt").read_text().splitlines()[0].split()
    assert float(first[3]) == pytest.approx((4.5 + 0.5) / 10)  # DSO's relative format
    np.testing.assert_allclose(read_dso_camera(rel / "camera.txt")[0], k, atol=1e-9)
    assert "dso_dataset files=" in (rel / "README.txt").read_text()


def test_export_rejects_bad_input(tmp_path):
    img = np.zeros((8, 10), np.uint8)
    with pytest.raises(ValueError, match="2 images but 3 timestamps"):
        export_dso_sequence(tmp_path / "a", [img, img], np.zeros(3), np.ones(4), (10, 8))
    with pytest.raises(ValueError, match=r"image 0 must be \(8, 10\) uint8"):
        export_dso_sequence(tmp_path / "b", [img.T], np.zeros(1), np.ones(4), (10, 8))


def test_png_frames_are_linked_not_encoded_again(tmp_path):
    """Frames given as PNG files (src.correct's frames/) reach DSO's layout byte for byte, in
    their (any) PNG encoding; a file of another size or a colour one is refused by name."""
    rng = np.random.default_rng(1)
    src = tmp_path / "frames"
    src.mkdir()
    paths = []
    for i in range(2):
        paths.append(src / f"{i}.png")
        # an encoding DSO's writer would not choose (no compression): a re-encode changes bytes
        cv2.imwrite(
            str(paths[-1]),
            rng.integers(0, 256, (8, 10), np.uint8),
            [cv2.IMWRITE_PNG_COMPRESSION, 0],
        )
    out = export_dso_sequence(
        tmp_path / "dso", paths, np.array([0.0, 0.05]), np.array([9.0, 9, 4.5, 3.5]), (10, 8)
    )
    for i, p in enumerate(paths):
        assert (out / "images" / f"{i:05d}.png").read_bytes() == p.read_bytes()
    colour = tmp_path / "c.png"
    cv2.imwrite(str(colour), np.zeros((8, 10, 3), np.uint8))
    with pytest.raises(ValueError, match=r"image 0 \(.*c\.png\) must be \(8, 10\) uint8 grey"):
        export_dso_sequence(
            tmp_path / "x", [colour], np.zeros(1), np.array([9.0, 9, 4.5, 3.5]), (10, 8)
        )
    with pytest.raises(ValueError, match=r"must be \(8, 10\) uint8 grey, got \(8, 9\)"):
        cv2.imwrite(str(colour), np.zeros((8, 9), np.uint8))
        export_dso_sequence(
            tmp_path / "y", [colour], np.zeros(1), np.array([9.0, 9, 4.5, 3.5]), (10, 8)
        )
