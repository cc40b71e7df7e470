"""Cameras of any size, aspect, field of view and lens (``raw_resolution``, ``fov_deg``,
``distortion_model``, ``distortion``: ``src.sim.rig.scaled_rig``): the TUM rig's recordings stay
bit for bit what they were, every format states the camera the truth renders, the input layer
reads it back, and ``src.correct method=gyro score=true`` scores against that truth."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from src.data.prepare import prepare_dataset
from src.data.recording import open_recording
from src.data.rosbag.reader import open_bag
from src.evaluation.verify import TARGETS, verify_sequence
from src.formats.rosbag import camera_info_fields
from src.formats.sensor import TUM_RAW_RESOLUTION
from src.geometry import lens_project
from src.sim import SimTruth, record_dataset
from src.sim.config import SimConfig
from src.sim.rig import horizontal_fov_deg, scaled_rig, tum_rig
from src.sim.truth import rig_to_dict
from src.sim.writers import BAG_TOPICS
from tests.conftest import correct_run

RADTAN = dict(distortion_model="radtan", distortion=[-0.25, 0.06, 1e-3, -1e-3])
WIDE = dict(raw_resolution=(160, 90), fov_deg=100.0)  # 16:9, wider than the TUM rig
TUM_HFOV_DEG = 97.677216857649  # horizontal_fov_deg(tum_rig().cam1), printed once

# sha256 of rig_to_dict(scaled_rig(size)) (json, sorted keys) and _digest of the recordings
# record_dataset(out, seqs=(1,), frames=2, seed=5, raw_resolution=size, fmt=fmt) (their text
# files and PNG frames, not the encoded mp4 / db3 / bag containers), made with the 5:4-only
# simulator of commit 22dbfc1: the defaults must not change a byte of them
RIG_SHA = {
    (1280, 1024): "eacc15e9a694298c8dd2b56aac3613952c313de826393a2414103b9d33f7f6cb",
    (640, 512): "89d96faf56a3f557ceb4bf7554125e54bc17522252f7c4aa7575fbe795c1ba1d",
    (320, 256): "c29deab0c44b45f2f12b8ac071463c2b8d0fe990273000ee2806bf8fe0076f50",
    (160, 128): "64018cf09eda75f0939ce2e929e9eeb5f05d63696eab3691e836c550aeb904ef",
    (80, 64): "80114ef8b2332c3570cc6696143d55e30119a567dbb5ed07a315c57f5807166d",
}
RECORDING_SHA = {
    ("tumrs", (80, 64)): "5fe5894d5e85b14b1b23531dc0f8ca319436b498179de8da1eccada379225b85",
    ("euroc", (100, 80)): "faddc16421cfd9ae08770babe708e15d727255a313022bfb5d3577ce264fdbd4",
    ("whu", (80, 64)): "db10a94bb8b165bb9898785358de57c70c734eb04d9d74d7191da1db8ea0a3c7",
    ("rosbag2", (80, 64)): "19c33cef3505560a9d159c54dbf0d6059a31aed459f992eb1123ff51ce8cd20a",
    ("gcsv", (80, 64)): "e950624d53457069a2700f20ad41454a696d3e51cdf6464e72f3feefb327710a",
}


def _digest(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.suffix not in (".mp4", ".db3", ".bag", ".mcap"):
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def _open(seq: Path, fmt: str):
    return open_recording(seq, **({"lens": str(seq / "lens.json")} if fmt == "gcsv" else {}))


# ------------------------------------------------------------------------ the TUM rig, unchanged
def test_tum_rig_at_5_4_sizes_is_unchanged():
    for size, sha in RIG_SHA.items():
        d = rig_to_dict(scaled_rig(size))
        assert hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest() == sha, size
    assert horizontal_fov_deg(tum_rig().cam1) == pytest.approx(TUM_HFOV_DEG, abs=1e-9)


@pytest.mark.parametrize(("fmt", "size"), list(RECORDING_SHA))
def test_recordings_at_the_defaults_are_bit_identical(tmp_path, fmt, size):
    record_dataset(tmp_path, seqs=(1,), frames=2, seed=5, raw_resolution=size, fmt=fmt,
                   progress=False)  # fmt: skip
    assert _digest(tmp_path) == RECORDING_SHA[(fmt, size)]
    meta = json.loads((tmp_path / next(tmp_path.iterdir()).name / "sim" / "meta.json").read_text())
    assert not {"fov_deg", "distortion_model", "distortion"} & set(meta["settings"])


# ------------------------------------------------------------------------------------ the rig
@pytest.mark.parametrize(
    ("size", "kw"),
    [((320, 180), {"fov_deg": 100.0}), ((320, 180), {}), ((200, 300), {"fov_deg": 70.0}),
     ((320, 240), {"fov_deg": 90.0, **RADTAN}), ((160, 160), {"distortion": [0.0] * 4,
                                                             "distortion_model": "radtan"})],
)  # fmt: skip
def test_any_size_aspect_and_field_of_view(size, kw):
    rig, tum = scaled_rig(size, **kw), tum_rig()
    w = size[0]
    fov = kw.get("fov_deg", TUM_HFOV_DEG)  # null: the TUM rig's, also through another lens
    assert horizontal_fov_deg(rig.cam1) == pytest.approx(fov, abs=1e-7)
    m = rig.cam1.intrinsics[0] / (tum.cam1.intrinsics[0] * w / TUM_RAW_RESOLUTION[0])
    for name in ("cam0", "cam1"):
        cam, ref = getattr(rig, name), getattr(tum, name)
        assert cam.resolution == size
        assert cam.distortion_model == kw.get("distortion_model", "equidistant")
        want_d = kw.get("distortion", ref.distortion)
        np.testing.assert_array_equal(cam.distortion, want_d)
        # the principal point keeps its place relative to the image, per axis (pixel centres)
        for i, n in ((2, 0), (3, 1)):
            rel = (cam.intrinsics[i] + 0.5) / size[n]
            assert rel == pytest.approx((ref.intrinsics[i] + 0.5) / TUM_RAW_RESOLUTION[n])
        # one focal factor for both cameras; the TUM rig's own fy / fx (square to 2e-4)
        k = cam.intrinsics
        assert k[0] == pytest.approx(m * ref.intrinsics[0] * w / TUM_RAW_RESOLUTION[0])
        assert k[1] / k[0] == pytest.approx(ref.intrinsics[1] / ref.intrinsics[0], rel=1e-12)
    if not kw:  # the TUM lens at its own field of view: the TUM intrinsics scaled by W / 1280
        assert m == 1.0


@pytest.mark.parametrize("lens", [{}, {"distortion_model": "radtan",
                                  "distortion": [-0.25, 0.06, 0.0, 0.0]}])  # fmt: skip
def test_field_of_view_through_the_lens(lens):
    """The field of view is the angle between the rays of the left and right image borders on
    the principal row through the camera's own lens: here found independently, by bisection on
    the angle of a ray in the x-z plane (which a radially symmetric lens keeps on that row)
    until it projects onto the border."""
    cam = scaled_rig((320, 180), fov_deg=100.0, **lens).cam1
    k = torch.tensor(cam.intrinsics, dtype=torch.float64)
    D = torch.tensor(cam.distortion, dtype=torch.float64)
    model = cam.distortion_model
    half = []
    for sign, border in ((-1, -0.5), (1, 319.5)):
        lo, hi = 0.0, 1.5
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            X = torch.tensor([[sign * math.sin(mid), 0.0, math.cos(mid)]], dtype=torch.float64)
            uv = lens_project(X, k, model, D)[0]
            assert float(uv[1]) == pytest.approx(cam.intrinsics[3], abs=1e-9)
            lo, hi = (mid, hi) if (float(uv[0]) - border) * sign < 0 else (lo, mid)
        half.append(mid)
    assert math.degrees(sum(half)) == pytest.approx(100.0, abs=1e-7)


# ----------------------------------------------------------- every format, read back, the truth
CASES = [(f, {}) for f in ("tumrs", "euroc", "whu", "rosbag1", "rosbag2", "mcap", "gcsv")]
CASES += [(f, RADTAN) for f in ("euroc", "rosbag1", "mcap", "gcsv")]


@pytest.mark.parametrize(
    ("fmt", "lens"), CASES, ids=[f"{f}-{len(k) and 'radtan'}" for f, k in CASES]
)
def test_every_format_states_the_camera_of_the_truth(tmp_path, fmt, lens):
    seq = record_dataset(tmp_path, seqs=(1,), frames=2, fmt=fmt, progress=False,
                         **WIDE, **lens)[0]  # fmt: skip
    cfg = SimConfig.from_mapping({"format": fmt, **WIDE, **lens})
    truth = SimTruth.load(seq)
    want = cfg.rig.cam1
    for name in ("cam0", "cam1"):  # the truth folder holds the rig of these settings
        got, ref = getattr(truth.rig, name), getattr(cfg.rig, name)
        np.testing.assert_array_equal(got.intrinsics, ref.intrinsics)
        np.testing.assert_array_equal(got.distortion, ref.distortion)
        assert (got.distortion_model, got.resolution) == (ref.distortion_model, ref.resolution)
    rec = _open(seq, fmt)  # the input layer (src.data.readers), as src.calibrate / correct
    cam = rec.camera
    assert rec.format == fmt and cam.resolution == (160, 90) == want.resolution
    assert cam.distortion_model == want.distortion_model
    np.testing.assert_array_equal(cam.intrinsics, want.intrinsics)
    np.testing.assert_array_equal(cam.distortion, want.distortion)
    assert cam.row_delay_s == pytest.approx(truth.row_delay_s, rel=1e-12)
    assert rec.read_frame(0).shape == (90, 160)
    if fmt in ("rosbag1", "mcap"):  # the bag's CameraInfo states the lens too
        bag = open_bag(seq / ("seq1.bag" if fmt == "rosbag1" else "seq1"))
        try:
            conns = [c for c in bag.connections if c.topic == BAG_TOPICS["camera_info"]]
            c, _, raw = next(iter(bag.messages(connections=conns)))
            info = camera_info_fields(bag.deserialize(raw, c.msgtype))
        finally:
            bag.close()
        assert info["distortion_model"] == want.distortion_model
        np.testing.assert_array_equal(info["intrinsics"], want.intrinsics)
        np.testing.assert_array_equal(info["distortion"], want.distortion)
    if fmt == "tumrs":  # both cameras in the stereo camchain
        doc = yaml.safe_load((seq / "dso" / "camchain.yaml").read_text())
        assert doc["cam0"]["intrinsics"] == truth.rig.cam0.intrinsics.tolist()
    # the truth renders through the same lens: its flow of a static scene point is exact
    uv = np.array([[3.0, 4.0], [80.0, 45.0], [150.0, 80.0]])
    flow = truth.rs_gs1_flow(int(truth.frame_ns[0]), uv)
    assert np.isfinite(flow).all() and np.abs(flow).max() < 20


# -------------------------------------------------------------------------------- bad settings
@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({**RADTAN, "fmt": "tumrs"}, r"distortion_model radtan is not recorded with format=tumrs"),
        ({**RADTAN, "fmt": "whu"}, r"distortion_model radtan is not recorded with format=whu"),
        ({"distortion_model": "radtan", "fmt": "euroc"}, r"distortion_model=radtan needs distorti"),
        ({"distortion_model": "kannala", "fmt": "euroc"}, r"distortion_model must be one of"),
        ({"distortion": [0.1, 0.2]}, r"distortion must be 4 finite numbers .*equidistant"),
        ({"distortion": "wide"}, r"distortion must be 4 finite numbers"),
        ({"fov_deg": 0}, r"fov_deg must be degrees in \(0, 180\)"),
        ({"fov_deg": 180.0}, r"fov_deg must be degrees in \(0, 180\)"),
        ({"fov_deg": True}, r"fov_deg must be degrees"),
        ({"fov_deg": 160.0, "fmt": "euroc", "distortion_model": "radtan",
          "distortion": [-0.3, 0.0, 0.0, 0.0]}, r"fov_deg=160: the radtan lens .* sees at most"),
        ({"fov_deg": 80.0, "raw_resolution": (160, 160), "fmt": "euroc",
          "distortion_model": "radtan", "distortion": [-0.3, 0.0, 0.0, 0.0]},
         r"distortion=.*radtan.*the lens of cam0 has no inverse at pixel"),
    ],
)  # fmt: skip
def test_bad_camera_settings_fail_before_anything_is_written(tmp_path, kw, match):
    kw = {"raw_resolution": (160, 90), **kw}
    fmt = kw.pop("fmt", "tumrs")
    with pytest.raises(ValueError, match=match):
        record_dataset(tmp_path / "raw", seqs=(1,), frames=2, fmt=fmt, progress=False, **kw)
    assert not (tmp_path / "raw").exists()


def test_hydra_keys(make_config, tmp_path: Path):
    """``python -m src.simulate raw_resolution=[W,H] fov_deg=... distortion_model=...
    distortion=[...]`` (conf/simulate.yaml composes the keys in)."""
    from src.simulate import simulate

    out = tmp_path / "raw"
    cfg = make_config(
        "simulate",
        [f"out_dir={out}", "seqs=[1]", "frames=1", "raw_resolution=[96,64]", "fov_deg=80",
         "format=euroc", "distortion_model=radtan", "distortion=[-0.1,0.01,0,0]",
         "progress=false"],
    )  # fmt: skip
    (seq,) = simulate(cfg)
    settings = json.loads((seq / "sim" / "meta.json").read_text())["settings"]
    assert settings["fov_deg"] == 80 and settings["distortion"] == [-0.1, 0.01, 0, 0]
    assert settings["distortion_model"] == "radtan" and settings["raw_resolution"] == [96, 64]
    cam = open_recording(seq).camera
    assert cam.distortion_model == "radtan" and cam.resolution == (96, 64)
    assert horizontal_fov_deg(SimTruth.load(seq).rig.cam1) == pytest.approx(80.0, abs=1e-7)


# ---------------------------------------------------------------- src.correct, scored on it
@pytest.mark.parametrize(
    ("fmt", "lens"), [("tumrs", {}), ("euroc", RADTAN)], ids=["equi", "radtan"]
)
def test_gyro_correction_scores_better_on_any_camera(tmp_path, fmt, lens):
    """``python -m src.correct input=<a 320 x 180, 100 degree recording> method=gyro score=true``:
    the input layer's camera, the truth's flow through the same lens, the EPE improves."""
    seq = record_dataset(tmp_path / "raw", seqs=(1,), frames=4, seed=11, fmt=fmt,
                         raw_resolution=(320, 180), fov_deg=100.0, progress=False,
                         **lens)[0]  # fmt: skip
    s = correct_run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'out'}", "method=gyro",
                               "score=true"])  # fmt: skip
    score = s["score"]
    assert s["frames_written"] == 4 and s["frames_skipped"] == []
    assert score["epe_input"] > 1.0  # several pixels of rolling-shutter distortion
    assert score["epe_corrected"] < 0.25 * score["epe_input"], score
    assert score["psnr_corrected"] > score["psnr_input"] + 3.0


# ------------------------------------------------------------------- src.prepare processes it
def test_prepare_processes_a_recording_of_another_aspect(tmp_path):
    """``python -m src.prepare raw_dir=<a 4:3, 100 degree tumrs recording> resolution=[256,192]``
    meets the verification's targets against the truth; a processed size of another aspect
    (256 x 256) is no stretched image either: the rectified camera has square pixels (fx = fy)
    and crops the field of view to the asked aspect, and the truth agrees with it as well."""
    raw = tmp_path / "raw"
    record_dataset(raw, seqs=(1,), frames=5, seed=3, raw_resolution=(320, 240), fov_deg=100.0,
                   progress=False)  # fmt: skip
    for size in ((256, 192), (256, 256)):
        out = tmp_path / f"p{size[1]}"
        prepare_dataset(raw, out, size, progress=False)
        cam = np.load(out / "seq01" / "cam1" / "camera.npy")
        assert cam[0] == cam[1]  # fx = fy
        report = verify_sequence(raw / "dataset-seq1", out / "seq01", image_frames=0)
        assert report["frames"] == 5
        for key in ("gs1_flow_error_mean_px", "gt_pixel_share", "depth_rel_error_median"):
            op, target = TARGETS[key]
            assert (report[key] <= target) if op == "<=" else (report[key] >= target), key
        assert report["table1_input_epe_exact_px"] > 3.0  # the motion is the paper's size
