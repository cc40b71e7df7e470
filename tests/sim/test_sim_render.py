"""Renderer and shutters: held-still RS == GS, RS rows == GS renders at the row times."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from src.data.tumrs import read_sequence
from src.sim import SimTruth, record_dataset
from src.sim.renderer import Renderer
from src.sim.textures import texture_bank


def _renderer(truth: SimTruth, cam: str, supersample: bool = True) -> Renderer:
    return Renderer(truth.scene, texture_bank(), getattr(truth.rig, cam), supersample)


def _gs(truth: SimTruth, cam: str, t_ns, renderer: Renderer) -> np.ndarray:
    T = torch.from_numpy(truth.T_world_cam(cam, np.int64(t_ns)))[0]
    return renderer.render(T[:3, :3], T[:3, 3])


def test_recorded_images_are_8bit_grayscale(tiny_recording: Path):
    seq = read_sequence(tiny_recording / "dataset-seq1")
    img = cv2.imread(str(seq.cam1_images[0]), cv2.IMREAD_UNCHANGED)
    assert img.dtype == np.uint8 and img.shape == (128, 160)
    assert img.std() > 20  # textured, not flat


def test_gs_image_is_cam0_at_frame_time(tiny_recording: Path):
    root = tiny_recording / "dataset-seq1"
    seq, truth = read_sequence(root), SimTruth.load(root)
    ref = _gs(truth, "cam0", seq.frame_ns[1], _renderer(truth, "cam0"))
    np.testing.assert_array_equal(cv2.imread(str(seq.cam0_images[1]), cv2.IMREAD_UNCHANGED), ref)


def test_camera_held_still_rs_equals_gs(tmp_path: Path, tiny):
    root = record_dataset(
        tmp_path / "raw", seqs=(1,), seed=5, motion=dict(rot_rate_rms=0.0, trans_speed_rms=0.0),
        **tiny,
    )[0]  # fmt: skip
    seq, truth = read_sequence(root), SimTruth.load(root)
    rs = cv2.imread(str(seq.cam1_images[2]), cv2.IMREAD_UNCHANGED)
    gs = _gs(truth, "cam1", seq.frame_ns[2], _renderer(truth, "cam1"))
    np.testing.assert_array_equal(rs, gs)
    # and the stereo pair really differs (cam1 is 0.109 m beside cam0)
    assert np.abs(rs.astype(int) - cv2.imread(str(seq.cam0_images[2]), 0)).mean() > 5


@pytest.mark.parametrize("supersample", [False, True])
def test_rs_row_equals_gs_render_at_row_time(tiny_recording: Path, supersample: bool):
    root = tiny_recording / "dataset-seq1"
    truth = SimTruth.load(root)
    rend = _renderer(truth, "cam1", supersample)
    ns = int(truth.frame_ns[1])
    tau = truth.row_tau(ns)  # seconds since t0 of every raw row (exact, as the writer uses)
    T_rows = truth.pose_tau("cam1", tau)
    # the recorded RS image (supersampled) or a fresh one without supersampling
    rs = rend.render(T_rows[:, :3, :3], T_rows[:, :3, 3])
    if supersample:
        seq = read_sequence(root)
        np.testing.assert_array_equal(rs, cv2.imread(str(seq.cam1_images[1]), 0))
    h = rs.shape[0]
    diffs = []
    for r in (0, 1, h // 3, h // 2, h - 1):
        T = truth.pose_tau("cam1", tau[r : r + 1])[0]
        gs = rend.render(T[:3, :3], T[:3, 3])
        diffs.append(np.abs(gs[r].astype(int) - rs[r].astype(int)))
    d = np.concatenate(diffs)
    # far from the row, the GS renders differ from the RS image (the camera moves)
    assert np.abs(gs[0].astype(int) - rs[0].astype(int)).mean() > 1
    if supersample:
        # edge pixels are supersampled where the neighbouring rows' poses decide; rare
        assert (d == 0).mean() > 0.95
    else:
        assert d.max() <= 1 and (d == 0).mean() > 0.995


def test_texture_bank_sampling():
    bank = texture_bank()
    assert len(bank) >= 20 and "brick" in bank.names
    tex = torch.tensor([0, 3], dtype=torch.int64)
    lvl0 = torch.from_numpy(bank.levels[0])
    # texel centres at level 0 return the texel
    u = torch.tensor([(10 + 0.5) / 512, (200 + 0.5) / 512], dtype=torch.float64)
    v = torch.tensor([(7 + 0.5) / 512, (300 + 0.5) / 512], dtype=torch.float64)
    got = bank.sample(tex, u, v, torch.zeros(2, dtype=torch.float64))
    assert got[0] == pytest.approx(float(lvl0[0, 7, 10]), abs=1e-3)
    assert got[1] == pytest.approx(float(lvl0[3, 300, 200]), abs=1e-3)
    # half-way between two texels: their mean (bilinear)
    mid = bank.sample(tex[:1], u[:1] + 0.5 / 512, v[:1], torch.zeros(1, dtype=torch.float64))
    assert float(mid) == pytest.approx(float(lvl0[0, 7, 10:12].mean()), abs=1e-3)
    # mirrored repeat: period 2, symmetric around 1
    u2 = torch.rand(50, dtype=torch.float64)
    v2 = torch.rand(50, dtype=torch.float64)
    t2 = torch.zeros(50, dtype=torch.int64) + 5
    lod = torch.full((50,), 1.5, dtype=torch.float64)
    a = bank.sample(t2, u2, v2, lod)
    torch.testing.assert_close(bank.sample(t2, 2.0 - u2, v2, lod), a)
    torch.testing.assert_close(bank.sample(t2, u2 + 4.0, v2 - 2.0, lod), a)
    # the coarsest level is the texture mean
    top = bank.sample(t2[:1], u2[:1], v2[:1], torch.tensor([99.0], dtype=torch.float64))
    assert float(top) == pytest.approx(float(bank.levels[0][5].astype(np.float64).mean()), abs=1e-5)
