"""``method=gyro`` by inverse mapping (``src.inference.gyro_remap``) against the forward path it
replaced (forward flow + ``correct_image`` on the undistorted image) and the simulator's truth."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from src.correction import sample_bilinear
from src.correction.rotation_remap import solve_sources
from src.data.images import read_gray
from src.data.recording import open_recording
from src.data.undistort import build_undistortion
from src.inference.gyro_remap import GyroRemap, default_step
from src.inference.outdir import frame_path
from src.inference.score import TruthScorer, masked_psnr_ssim
from src.inference.stream import CorrectOptions, FrameResult, correct_recording, frame_plan
from src.sim import record_dataset

RAW = (320, 256)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    root = tmp_path_factory.mktemp("gyro_remap")
    seq = record_dataset(
        root, seqs=(1,), frames=4, seed=5, raw_resolution=RAW, fmt="euroc", progress=False
    )[0]
    return open_recording(seq)


def _setup(rec, ref_row="first", size=RAW):
    und = build_undistortion(rec.camera, size)
    opts = CorrectOptions(method="gyro", ref_row=ref_row, progress=False)
    plan = frame_plan(rec, und, opts, needs_imu=True)
    idx = np.nonzero(plan.keep)[0]
    assert len(idx) >= 3
    gyro = GyroRemap(rec, und, plan.ref_ns, plan.ref_index, iters=opts.iters)
    raws = [read_gray(rec.images[i], tuple(rec.camera.resolution)) for i in idx]
    rot = gyro.rotations(gyro.row_imu(plan.row0_s[idx]))
    return und, plan, idx, gyro, raws, rot


def _inverse(flow: torch.Tensor, grid: torch.Tensor, iters: int = 30) -> torch.Tensor:
    """The source ``p`` of every GS pixel ``q`` under a forward flow: ``p + F(p) = q`` by
    fixed-point iteration on the bilinearly sampled flow (an independent inverse)."""
    f = flow.permute(0, 3, 1, 2).double()
    p = grid.expand(len(flow), -1, -1, -1).clone()
    for _ in range(iters):
        p = grid - sample_bilinear(f, p, padding="border").permute(0, 2, 3, 1)
    return p


@pytest.mark.parametrize("ref_row", ["first", "middle"])
def test_inverse_map_is_the_forward_flow_inverted(recording, ref_row):
    """Where every GS pixel reads the undistorted RS image: within 0.05 px of the inverse of the
    forward path's flow (rotation_only_flow on the scan-line LUT), 0.01 px on average."""
    und, _plan, idx, gyro, _raws, rot = _setup(recording, ref_row)
    w, h = und.size
    q = torch.from_numpy(np.stack(np.meshgrid(np.arange(w), np.arange(h)), -1)).double()
    pts = solve_sources(rot, gyro.remap.k, gyro.remap.camera, q.reshape(-1, 2), iters=4)
    p_new = pts.pixel.reshape(len(idx), h, w, 2)
    p_old = _inverse(gyro.flow(rot), q[None])
    inside = ((p_old >= 0) & (p_old <= torch.tensor([w - 1.0, h - 1.0]))).all(-1)
    inside &= torch.from_numpy(und.valid)
    err = (p_new - p_old).norm(dim=-1)[inside]
    assert float(err.mean()) < 0.01
    assert float(err.quantile(0.99)) < 0.05
    # and the motion is real: the sources move by pixels
    assert float((p_new - q).norm(dim=-1)[inside].mean()) > 1.0


def test_frames_match_the_forward_path_and_the_truth(recording):
    """The corrected frames against the true global-shutter images: at least as good as the
    forward path's (PSNR within 0.5 dB below it at worst), far better than the input, and their
    sources as close to the true ones as the forward path's (within 0.05 px)."""
    und, plan, idx, gyro, raws, rot = _setup(recording)
    new = gyro(list(map(gyro.source, raws)), rot)
    old = gyro.forward_correct(raws, rot, iters=4)
    scorer = TruthScorer(recording, und)
    w, h = und.size
    q = torch.from_numpy(np.stack(np.meshgrid(np.arange(w), np.arange(h)), -1)).double()
    pts = solve_sources(rot, gyro.remap.k, gyro.remap.camera, q.reshape(-1, 2), iters=4)
    p_new = pts.pixel.reshape(len(idx), h, w, 2)
    p_old = _inverse(gyro.flow(rot), q[None])
    psnr = {"input": [], "old": [], "new": []}
    for j, i in enumerate(idx):
        rs = und.apply(raws[j])
        frame = FrameResult(
            int(i), int(recording.frame_ns[i]), int(plan.out_ns[i]), rs, new[j], None,
            float(plan.row0_s[i]), True,
        )  # fmt: skip
        gs = scorer.true_image(frame)
        for key, img in (("input", rs), ("old", old[j]), ("new", new[j])):
            psnr[key].append(masked_psnr_ssim(img, gs, und.valid)[0])
        # sources against the truth: the true forward flow at the source lands on q
        true = torch.from_numpy(scorer.true_flow(frame)).permute(2, 0, 1)[None].double()
        errs = {}
        for name, p in (("old", p_old[j : j + 1]), ("new", p_new[j : j + 1])):
            t = sample_bilinear(true, p, padding="border").permute(0, 2, 3, 1)
            errs[name] = (p + t - q).norm(dim=-1)[0]
        ok = torch.from_numpy(und.valid) & torch.isfinite(errs["old"]) & torch.isfinite(errs["new"])
        assert abs(float(errs["new"][ok].mean()) - float(errs["old"][ok].mean())) < 0.05
        assert psnr["new"][-1] > psnr["old"][-1] - 0.5
    assert np.mean(psnr["new"]) > np.mean(psnr["input"]) + 3.0
    assert np.mean(psnr["new"]) > np.mean(psnr["old"]) - 0.5


def test_stream_writes_the_inverse_mapping_frames(recording, tmp_path):
    """``correct_recording(method=gyro)`` writes GyroRemap's frames, computes the forward flow
    only for callbacks that need it, and the video callback still gets its RS input."""
    import cv2

    und, plan, idx, gyro, raws, rot = _setup(recording)
    expected = gyro(list(map(gyro.source, raws)), rot)
    got: list[FrameResult] = []
    opts = CorrectOptions(method="gyro", progress=False, batch_size=2)
    summary = correct_recording(recording, tmp_path / "a", und, opts, on_frame=[got.append])
    assert summary["frames_written"] == len(idx)
    for j, i in enumerate(idx):
        png = cv2.imread(str(frame_path(tmp_path / "a", plan.out_ns[i])), 0)
        assert np.array_equal(png, expected[j])
        assert got[j].flow is None and got[j].rs.shape == (und.size[1], und.size[0])
    got.clear()
    correct_recording(recording, tmp_path / "b", und, opts, on_frame=[got.append], need_all=True)
    flows = gyro.flow(rot).numpy()
    assert np.allclose(np.stack([g.flow for g in got]), flows)
    assert set(summary["fps"]) >= {"read", "imu", "projection", "correction", "write", "total"}


def test_resized_output_reads_the_resized_raw_image(recording):
    """A smaller output camera: the raw image is resized first (as the undistortion does) and
    the map is solved in the resized image; still the forward path's frames."""
    und, _plan, _idx, gyro, raws, rot = _setup(recording, size=(160, 128))
    assert gyro.source(raws[0]).shape == (128, 160)
    new = gyro(list(map(gyro.source, raws)), rot)
    old = gyro.forward_correct(raws, rot, iters=4)
    diff = np.abs(np.stack(new).astype(int) - old)[:, und.valid]
    assert np.median(diff) <= 3


def test_default_step_grows_with_the_image():
    assert default_step((160, 128)) == 8
    assert default_step((640, 512)) == 16
    assert default_step((1920, 1080)) == 32
