"""Recording: determinism, seeds, resume after interruption, and bad settings."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from src.sim import record_dataset
from src.utils.io import TMP_MARK, temp_path


def test_layout_of_a_sequence(tiny_recording: Path):
    """The TUM-RS files of docs/formats.md and nothing else, read with independent parsers: the
    frame times of the time base (sequence N: N * 1000 s + 1 s, then 1 / fps apart), the same
    names in both cameras and times.txt, 160 x 128 grey images, the IMU at its rate, the mocap
    rows, and a camchain stating the truth's row delay."""
    import cv2
    import numpy as np
    import yaml

    seq = tiny_recording / "dataset-seq1"
    meta = json.loads((seq / "sim" / "meta.json").read_text())
    frame_ns = [1_001_000_000_000 + round(k * 1e9 / 20.0) for k in range(3)]
    assert meta["frame_ns"] == frame_ns
    names = [f"{t}.png" for t in frame_ns]
    files = {str(p.relative_to(seq)) for p in seq.rglob("*") if p.is_file()}
    texts = {"dso/camchain.yaml", "dso/imu.txt", "dso/gt_imu.csv", "dso/cam0/times.txt"}
    truth = {f"sim/{n}" for n in ("meta.json", "rig.json", "scene.json", "trajectory.json")}
    images = {f"dso/{cam}/images/{n}" for cam in ("cam0", "cam1") for n in names}
    assert files == texts | truth | images | {"sim/biases.csv"}
    for rel in sorted(images):
        img = cv2.imread(str(seq / rel), cv2.IMREAD_UNCHANGED)
        assert img.shape == (128, 160) and img.dtype == np.uint8 and img.std() > 1, rel
    times = np.loadtxt(seq / "dso/cam0/times.txt", comments="#", dtype=str)
    assert times[:, 0].tolist() == [str(t) for t in frame_ns]
    np.testing.assert_allclose(times[:, 1].astype(float), np.array(frame_ns) * 1e-9, atol=1e-9)
    imu = np.loadtxt(seq / "dso/imu.txt", comments="#")
    assert imu.shape[1] == 7 and np.all(np.diff(imu[:, 0]) > 0)
    np.testing.assert_allclose(
        np.diff(imu[:, 0]), 1e9 / meta["settings"]["imu"]["rate_hz"], rtol=1e-6
    )
    assert imu[0, 0] <= frame_ns[0] and imu[-1, 0] >= frame_ns[-1] + meta["readout_s"] * 1e9
    gt = np.loadtxt(seq / "dso/gt_imu.csv", delimiter=",", comments="#")
    assert gt.shape[1] == 8
    np.testing.assert_allclose(np.linalg.norm(gt[:, 4:], axis=1), 1.0, atol=1e-9)
    chain = yaml.safe_load((seq / "dso/camchain.yaml").read_text())
    assert chain["cam0"]["resolution"] == chain["cam1"]["resolution"] == [160, 128]
    assert chain["cam1"]["line_delay"] == meta["row_delay_s"] and "line_delay" not in chain["cam0"]
    assert np.asarray(chain["cam1"]["T_cn_cnm1"]).shape == (4, 4)


def test_same_seed_gives_identical_files(tiny_recording: Path, tmp_path: Path, tiny, tree_bytes):
    again = tmp_path / "raw"
    record_dataset(again, seqs=(1, 2), seed=0, **tiny)
    assert tree_bytes(again) == tree_bytes(tiny_recording)


def test_different_seed_gives_other_scene_and_path(tiny_recording: Path, tmp_path: Path, tiny):
    other = record_dataset(tmp_path / "raw", seqs=(1,), seed=1, **tiny)[0]
    ref = tiny_recording / "dataset-seq1"
    for name in ("scene.json", "trajectory.json"):
        a = json.loads((ref / "sim" / name).read_text())
        b = json.loads((other / "sim" / name).read_text())
        assert a != b, name
    img = sorted((ref / "dso/cam1/images").iterdir())[0].name
    assert (ref / "dso/cam1/images" / img).read_bytes() != (
        other / "dso/cam1/images" / img
    ).read_bytes()


def test_sequences_differ_within_a_seed(tiny_recording: Path):
    a = json.loads((tiny_recording / "dataset-seq1/sim/scene.json").read_text())
    b = json.loads((tiny_recording / "dataset-seq2/sim/scene.json").read_text())
    assert a != b


def test_resume_after_interruption_is_byte_identical(
    tiny_recording: Path, tmp_path: Path, tiny, tree_bytes
):
    out = tmp_path / "raw"
    shutil.copytree(tiny_recording, out)
    seq = out / "dataset-seq2"
    frames = sorted((seq / "dso/cam1/images").iterdir())
    frames[1].unlink()  # one RS image lost
    sorted((seq / "dso/cam0/images").iterdir())[2].unlink()  # one GS image lost
    (seq / "dso/imu.txt").unlink()  # text file not written yet
    (seq / "dso/cam0/times.txt").unlink()
    stray = temp_path(frames[1])
    stray.write_bytes(b"half a png")  # interrupted mid-write
    kept = {p: p.stat().st_mtime_ns for p in out.rglob("*.png")}
    record_dataset(out, seqs=(1, 2), seed=0, **tiny)
    assert tree_bytes(out) == tree_bytes(tiny_recording)
    # finished frames were not redone
    assert {p: p.stat().st_mtime_ns for p in kept} == kept
    assert not list(out.rglob(f"*{TMP_MARK}*"))


def test_rerun_on_finished_recording_writes_nothing(tiny_recording: Path, tmp_path: Path, tiny):
    out = tmp_path / "raw"
    shutil.copytree(tiny_recording, out)
    mtimes = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    record_dataset(out, seqs=(1, 2), seed=0, **tiny)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == mtimes


def test_other_settings_on_existing_recording_fail_before_writing(
    tiny_recording: Path, tmp_path: Path, tiny, tree_bytes
):
    out = tmp_path / "raw"
    shutil.copytree(tiny_recording, out)
    before = tree_bytes(out)
    with pytest.raises(ValueError, match=r"other settings.*preset"):
        record_dataset(out, seqs=(1, 2), seed=0, **{**tiny, "preset": "slow"})
    assert tree_bytes(out) == before


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        (dict(fps=0.0), r"fps must be a finite number > 0"),
        (dict(fps=-20.0), r"fps must be a finite number > 0"),
        (dict(imu=dict(rate_hz=0.0)), r"imu\.rate_hz must be a finite number > 0"),
        (dict(mocap=dict(rate_hz=-120.0)), r"mocap\.rate_hz must be a finite number > 0"),
        (dict(readout_s=0.06), r"readout_s .*shorter than the frame interval"),
        (dict(fps=40.0, readout_s=0.03), r"readout_s .*shorter than the frame interval"),
        (dict(raw_resolution=(640, 1)), r"raw_resolution must be \[W, H\] with W, H >= 2"),
        (dict(preset="jogging"), r"preset must be one of"),
        (dict(fmt="kitti"), r"format must be one of"),
        (dict(frames=0), r"frames must be an int > 0"),
        (dict(seqs=(1, 1)), r"seqs must be distinct positive integers"),
        (dict(imu=dict(gyro_noise_density=-1.0)), r"imu\.gyro_noise_density must be .* >= 0"),
        (dict(imu=dict(gyro_noise=1.0)), r"unknown setting.*imu\.gyro_noise"),
        (dict(motion=dict(spin=1.0)), r"motion keys must be among"),
        (dict(colour=True), r"unknown simulator setting.*colour"),
    ],
)
def test_bad_settings_fail_before_anything_is_written(tmp_path: Path, tiny, overrides, match):
    out = tmp_path / "raw"
    kwargs = {**tiny, **overrides}
    fmt = kwargs.pop("fmt", "tumrs")
    with pytest.raises(ValueError, match=match):
        record_dataset(out, fmt=fmt, **kwargs)
    assert not out.exists()


def test_hydra_entry_point(make_config, tmp_path: Path):
    from src.simulate import simulate

    out = tmp_path / "hydra_raw"
    cfg = make_config(
        "simulate",
        [f"out_dir={out}", "seqs=[3]", "frames=2", "seed=0", "preset=slow",
         "raw_resolution=[80,64]", "progress=false"],
    )  # fmt: skip
    dirs = simulate(cfg)
    assert dirs == [out / "dataset-seq3"]
    meta = json.loads((out / "dataset-seq3/sim/meta.json").read_text())
    assert meta["settings"]["preset"] == "slow"
    assert meta["settings"]["raw_resolution"] == [80, 64]
    assert len(list((out / "dataset-seq3/dso/cam1/images").iterdir())) == 2


def test_hydra_entry_point_rejects_bad_resolution(make_config, tmp_path: Path):
    from src.simulate import simulate

    out = tmp_path / "hydra_raw"
    cfg = make_config("simulate", [f"out_dir={out}", "raw_resolution=[100,1]"])
    with pytest.raises(ValueError, match="raw_resolution"):
        simulate(cfg)
    assert not out.exists()


@pytest.mark.slow
def test_worker_processes_write_the_same_bytes(tmp_path: Path, tree_bytes):
    kwargs = dict(seqs=(2,), seed=0, frames=16, raw_resolution=(80, 64), progress=False)
    serial = record_dataset(tmp_path / "serial", workers=1, **kwargs)[0]
    parallel = record_dataset(tmp_path / "parallel", workers=2, **kwargs)[0]
    assert tree_bytes(parallel) == tree_bytes(serial)
