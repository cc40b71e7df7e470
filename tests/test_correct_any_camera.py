"""Networks for any camera (issue 29): the training set of many rigs, the canonical-camera depth,
the IMU-window pose network on a bottom-to-top readout at the recording's own camera, and the
shipped networks' names and their refusals (src.models.shipped)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from src.data.datamodules.processed import SizeBatchSampler
from src.data.datamodules.rigs import SimRigsDataModule, random_rigs
from src.inference.backends import Network
from src.inference.stream import depth_of
from src.models import shipped
from src.models.checkpoints import save_checkpoint
from src.models.components.fastnet import FastDepthNet, metric_depth
from src.models.components.imu_window_posenet import ImuWindowPoseNet
from src.models.depth_module import RsDepthLitModule
from src.models.pose_module import RsPoseLitModule
from src.sim import record_dataset
from src.utils.errors import UserError
from src.utils.io import file_sha256
from tests.conftest import correct_run as run


# ------------------------------------------------------------------------ the training set
def test_size_batches_hold_one_size_and_every_frame_once():
    sizes = np.array([0, 1, 0, 2, 1, 0, 0, 2, 1, 1, 0])
    sampler = SizeBatchSampler(sizes, batch_size=2, shuffle=True, seed=3)
    epoch1, epoch2 = list(sampler), list(sampler)
    for batches in (epoch1, epoch2):
        assert sorted(i for b in batches for i in b) == list(range(len(sizes)))
        assert all(len({int(sizes[i]) for i in b}) == 1 and 1 <= len(b) <= 2 for b in batches)
        assert len(batches) == len(sampler) == 3 + 2 + 1  # 5 of size 0, 4 of 1, 2 of 2
    assert epoch1 != epoch2  # reshuffled every epoch
    assert list(SizeBatchSampler(sizes, 2, shuffle=True, seed=3)) == epoch1  # seeded
    ordered = list(SizeBatchSampler(sizes, 4, shuffle=False))
    assert ordered == [[0, 2, 5, 6], [10], [1, 4, 8, 9], [3, 7]]


def test_random_rigs_are_seeded_and_span_the_ranges():
    rigs = random_rigs(8, seqs_per_rig=2, first_seq=5, seed=4)
    assert rigs == random_rigs(8, seqs_per_rig=2, first_seq=5, seed=4)
    assert [r["seqs"] for r in rigs[:2]] == [[5, 6], [7, 8]]
    for r in rigs:
        w, h = r["prepare"]["resolution"]
        assert r["sim"]["raw_resolution"] == [2 * w, 2 * h] and w % 32 == 0 and h % 32 == 0
        assert 70 <= r["sim"]["fov_deg"] <= 120 and 0.008 <= r["sim"]["readout_s"] <= 0.040
        assert 100 <= r["sim"]["imu"]["rate_hz"] <= 1000
    # the TUM lens: the same draws otherwise
    tum = random_rigs(8, seqs_per_rig=2, first_seq=5, seed=4, fov_deg=None)
    assert all("fov_deg" not in r["sim"] for r in tum)
    assert [r["sim"]["readout_s"] for r in tum] == [r["sim"]["readout_s"] for r in rigs]


def test_a_rig_list_is_checked_before_anything_is_recorded(tmp_path):
    kw = dict(raw_dir=tmp_path / "raw", root=tmp_path / "proc")
    with pytest.raises(UserError, match=r"needs data\.rigs"):
        SimRigsDataModule(**kw)
    with pytest.raises(UserError, match="sequence 2 is also rig 0's"):
        SimRigsDataModule(rigs=[{"seqs": [1, 2]}, {"seqs": [2, 3]}], **kw)
    with pytest.raises(UserError, match=r"data.rigs\[0\]: a rig holds seqs"):
        SimRigsDataModule(rigs=[{"seqs": [1], "camera": {}}], **kw)
    with pytest.raises(UserError, match=r"data\.random: unknown keys"):
        SimRigsDataModule(random={"count": 2, "colour": 1}, **kw)
    dm = SimRigsDataModule(rigs=[{"seqs": [9], "sim": {"imu": {"rate_hz": 150}}}],
                           sim={"frames": 4, "imu": {"acc_noise_density": 0.0}}, **kw)  # fmt: skip
    assert dm.rigs[0]["sim"] == {"frames": 4, "imu": {"acc_noise_density": 0.0, "rate_hz": 150}}
    assert dm.required_seqs == [9]
    assert not (tmp_path / "raw").exists()


# ------------------------------------------------------------------ canonical-camera depth
def test_canonical_depth_scales_with_the_focal_length():
    d = torch.full((2, 3, 4), 2.0)
    k = torch.tensor([[50.0, 50.0, 2.0, 1.0], [200.0, 200.0, 2.0, 1.0]])
    out = metric_depth(d, k, 100.0)
    assert out[0].unique().tolist() == [1.0] and out[1].unique().tolist() == [4.0]
    assert metric_depth(d, k, None) is d
    with pytest.raises(ValueError, match="needs the intrinsics"):
        metric_depth(d, None, 100.0)
    with pytest.raises(UserError, match="canonical_focal_px must be > 0"):
        FastDepthNet(canonical_focal_px=0.0)


def _constant_depth_network(tmp_path: Path, canonical: float | None) -> Network:
    """A FastDepthNet whose prediction layer is zero: its output is init_depth (3 m) everywhere
    before the canonical scaling."""
    from src.inference.backends import load_network

    net = FastDepthNet(width=4, canonical_focal_px=canonical)
    with torch.no_grad():
        net.pred.weight.zero_()
        net.pred.bias.zero_()
    path = save_checkpoint(tmp_path / "depth.ckpt", RsDepthLitModule(net), None)
    return load_network(path, "depth", "depth_ckpt")


def test_a_canonical_depth_network_sees_the_image_at_its_working_width(tmp_path):
    depth = _constant_depth_network(tmp_path, canonical=100.0)
    image = torch.rand(2, 1, 128, 512)
    k = torch.tensor([[400.0, 400.0, 255.5, 63.5]])
    d = depth_of(depth, image, k, max_width=256)  # seen at 256 x 64: fx 200
    assert d.shape == (2, 128, 512)
    torch.testing.assert_close(d, torch.full_like(d, 3.0 * 200.0 / 100.0), rtol=1e-5, atol=0)
    full = depth_of(depth, image, k, max_width=None)  # at the output size: fx 400
    torch.testing.assert_close(full, torch.full_like(d, 3.0 * 400.0 / 100.0), rtol=1e-5, atol=0)
    plain = _constant_depth_network(tmp_path, canonical=None)
    torch.testing.assert_close(depth_of(plain, image, k, 256), torch.full_like(d, 3.0))


# ------------------------------------------- bottom-to-top at the recording's own camera
@pytest.fixture(scope="module")
def btt_recording(tmp_path_factory) -> Path:
    """A rotation-only EuRoC recording read bottom to top (160 x 128, 8 frames)."""
    return record_dataset(
        tmp_path_factory.mktemp("btt"), seqs=(1,), frames=8, seed=12, raw_resolution=(160, 128),
        fmt="euroc", preset="rotation", readout_direction="bottom_to_top", readout_s=0.03,
        progress=False,
    )[0]  # fmt: skip


def test_an_imu_window_network_corrects_a_bottom_to_top_readout(btt_recording, tmp_path):
    """The IMU-window network with no translation is gyro integration: on a rotating camera read
    bottom to top it must score as method=gyro does (its rows' times negative: a sign error
    would double the rolling shutter instead of removing it), at the recording's own camera."""
    torch.manual_seed(0)
    net = ImuWindowPoseNet(0.3, 0.3, 100.0, knots=4, lever_arm=False)
    with torch.no_grad():
        net.weights.zero_()
    pose = save_checkpoint(tmp_path / "pose.ckpt",
                           RsPoseLitModule(net, [{"loss": "pose", "epochs": 1, "lr": 1e-3}]),
                           None)  # fmt: skip
    depth = save_checkpoint(tmp_path / "depth.ckpt",
                            RsDepthLitModule(FastDepthNet(width=4, canonical_focal_px=100.0)),
                            None)  # fmt: skip
    common = [f"input={btt_recording}", "score=true", "check=off", "max_frames=6"]
    gyro = run(tmp_path, [*common, "method=gyro", f"out_dir={tmp_path / 'gyro'}"])
    nets = run(tmp_path, [*common, "method=network", f"pose_ckpt={pose}",
                          f"depth_ckpt={depth}", f"out_dir={tmp_path / 'net'}"])  # fmt: skip
    g, n = gyro["score"], nets["score"]
    assert n["epe_corrected"] < 0.25 * n["epe_input"]
    assert abs(n["epe_corrected"] - g["epe_corrected"]) < 0.05 * g["epe_input"]
    assert nets["camera"]["size"] == [160, 128]  # the recording's own size, not a training one
    assert nets["camera"]["chosen_by"].startswith("OpenCV undistortion of the recording's")


# ------------------------------------------------------------------ the shipped networks
@pytest.fixture
def weights(tmp_path, monkeypatch) -> Path:
    """A weights folder with one real depth checkpoint and its manifest entry."""
    folder = tmp_path / "weights"
    path = save_checkpoint(folder / "depth.ckpt", RsDepthLitModule(FastDepthNet(width=4)), None)
    entry = {"file": path.name, "sha256": file_sha256(path)}
    (folder / shipped.MANIFEST).write_text(json.dumps({"depth": entry}))
    monkeypatch.setattr(shipped, "WEIGHTS_DIR", folder)
    return folder


def test_shipped_names_resolve_to_the_checked_file(weights):
    assert shipped.shipped_path("shipped:depth", "depth_ckpt", "depth") == weights / "depth.ckpt"
    with pytest.raises(UserError, match="no such shipped network"):
        shipped.shipped_path("shipped:colour", "depth_ckpt")
    with pytest.raises(UserError, match=r"is a depth network .* pose_ckpt needs a pose network"):
        shipped.shipped_path("shipped:depth", "pose_ckpt", "pose")
    with pytest.raises(UserError, match=r"pose\.ckpt or its entry .* is missing"):
        shipped.shipped_path("shipped:pose", "pose_ckpt", "pose")


def test_a_truncated_shipped_file_is_refused_by_name(weights, tmp_path):
    path = weights / "depth.ckpt"
    shutil.copy(path, tmp_path / "whole.ckpt")
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(UserError, match=r"depth.ckpt is not the file .*truncated or replaced"):
        shipped.shipped_path("shipped:depth", "depth_ckpt", "depth")
    from src.models.checkpoints import read_checkpoint

    with pytest.raises(UserError, match="SHA-256 differs"):
        read_checkpoint("shipped:depth", "ckpt")


def test_networks_for_any_camera_export_at_a_size_and_run_in_onnx(btt_recording, tmp_path):
    """src.export size=[W,H] of networks without a training camera; src.correct feeds the
    exported pose network its export size's rows and the depth network its own export size,
    and the correction matches the checkpoints' (same weights)."""
    from src.inference.model_export import ExportError, run_export
    from tests.conftest import compose_config

    torch.manual_seed(1)
    pose = save_checkpoint(tmp_path / "pose.ckpt", RsPoseLitModule(
        ImuWindowPoseNet(0.3, 0.3, 100.0, knots=4, lever_arm=False),
        [{"loss": "pose", "epochs": 1, "lr": 1e-3}]), None)  # fmt: skip
    depth = save_checkpoint(tmp_path / "depth.ckpt", RsDepthLitModule(
        FastDepthNet(width=4, canonical_focal_px=100.0)), None)  # fmt: skip
    with pytest.raises(ExportError, match=r"give the image size to export it at, size=\[W,H\]"):
        run_export(compose_config("export", [f"ckpt={depth}", f"out={tmp_path / 'x.onnx'}"]))
    for ckpt, size in ((pose, "[160,128]"), (depth, "[96,77]")):
        out = tmp_path / f"{ckpt.stem}.onnx"
        written = run_export(compose_config("export", [f"ckpt={ckpt}", f"out={out}",
                                                       f"size={size}"]))  # fmt: skip
        assert written["max_abs_diff"] < 1e-4
        assert [written["input"]["width"], written["input"]["height"]] == json.loads(size)
    common = [f"input={btt_recording}", "method=network", "score=true", "check=off",
              "max_frames=4"]  # fmt: skip
    ref = run(tmp_path, [*common, f"pose_ckpt={pose}", f"depth_ckpt={depth}",
                         "depth_max_width=96", f"out_dir={tmp_path / 'torch'}"])  # fmt: skip
    onnx = run(tmp_path, [*common, f"pose_ckpt={tmp_path / 'pose.onnx'}",
                          f"depth_ckpt={tmp_path / 'depth.onnx'}",
                          f"out_dir={tmp_path / 'onnx'}"])  # fmt: skip
    assert onnx["camera"]["size"] == [160, 128]
    assert onnx["score"]["epe_corrected"] == pytest.approx(ref["score"]["epe_corrected"], rel=1e-3)
    with pytest.raises(UserError, match=r"was exported at 160x128"):
        run(tmp_path, [*common, f"pose_ckpt={tmp_path / 'pose.onnx'}",
                       f"depth_ckpt={tmp_path / 'depth.onnx'}", "size=[80,64]",
                       f"out_dir={tmp_path / 'bad'}"])  # fmt: skip


# ------------------------------------------------- the committed shipped networks themselves
@pytest.fixture(scope="module")
def unseen_camera(tmp_path_factory) -> Path:
    """A camera no training rig has: 192 x 108 (16:9), 95 deg, read bottom to top in 21 ms, a
    150 Hz IMU (EuRoC layout)."""
    return record_dataset(
        tmp_path_factory.mktemp("unseen"), seqs=(1,), frames=8, seed=13, fmt="euroc",
        raw_resolution=(192, 108), fov_deg=95.0, readout_s=0.021,
        readout_direction="bottom_to_top", imu={"rate_hz": 150.0}, progress=False,
    )[0]  # fmt: skip


def test_method_network_without_checkpoints_runs_the_shipped_networks(unseen_camera, tmp_path,
                                                                      caplog):  # fmt: skip
    """The issue's "Done when": method=network with no model option corrects a camera it never
    saw with the committed weights, says so once, and beats gyro integration on a translating
    handheld camera (the learned velocity)."""
    common = [f"input={unseen_camera}", "score=true", "check=off"]
    gyro = run(tmp_path, [*common, "method=gyro", f"out_dir={tmp_path / 'gyro'}"])
    with caplog.at_level("WARNING"):
        nets = run(tmp_path, [*common, "method=network", f"out_dir={tmp_path / 'net'}"])
    said = [r.message for r in caplog.records if "the networks shipped in" in r.message]
    assert len(said) == 1 and "shipped:pose and shipped:depth" in said[0]
    assert nets["camera"]["size"] == [192, 108]
    assert {Path(p).name for p in nets["checkpoints"].values()} == {"pose.ckpt", "depth.ckpt"}
    n, g = nets["score"], gyro["score"]
    assert n["epe_corrected"] < g["epe_corrected"] < n["epe_input"]


def test_src_eval_scales_a_canonical_depth_to_each_sequence_focal_length(tmp_path):
    """The pipeline of src.eval feeds the depth network the sequence's intrinsics: a canonical
    network whose output is 3 m everywhere gives 3 * fx / canonical_focal_px; with fx 10 and a
    canonical 15 px that is the sequence's true 2 m, so the oracle (true poses) with the
    predicted depth is exact, and with a canonical 30 px (1 m) it is not."""
    from src.data.processed import open_processed_sequence
    from src.evaluation.pipeline import evaluate_sequence
    from src.models.checkpoints import load_checkpoint_model
    from tests.evaluation.conftest import DEPTH, FX, H, write_sequence

    poses = np.zeros((2, H, 6))
    poses[..., 0] = np.array([0.01, 0.02])[:, None] * np.arange(H)[None]
    seq = open_processed_sequence(write_sequence(tmp_path / "p", 3, poses, np.zeros((2, H, 3))))
    epe = {}
    for canonical in (FX * 3.0 / DEPTH, 2 * FX * 3.0 / DEPTH):
        net = FastDepthNet(width=4, canonical_focal_px=canonical)
        with torch.no_grad():
            net.pred.weight.zero_()
            net.pred.bias.zero_()
        ckpt = save_checkpoint(tmp_path / f"d{canonical:g}.ckpt", RsDepthLitModule(net), None)
        model = load_checkpoint_model(ckpt, "depth", "depth_ckpt")
        run_ = evaluate_sequence(seq, tmp_path / f"run{canonical:g}", depth="pred",
                                 depth_model=model, row_delay_s=1e-4, progress=False)  # fmt: skip
        epe[canonical] = float(np.nanmean(run_.scores.epe["oracle"]))
    assert epe[FX * 3.0 / DEPTH] < 1e-5 < 0.01 < epe[2 * FX * 3.0 / DEPTH]
