"""The processed-layout reader: values, folder names, pack cache, errors naming what is wrong."""

from __future__ import annotations

import os
import pickle
import shutil

import numpy as np
import pytest

from src.data.processed import (
    ProcessedFormatError,
    find_processed_sequences,
    open_processed_sequence,
)
from tests.models.tiny_data import TINY_FRAMES, TINY_SIZE, write_tiny


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory):
    return write_tiny(tmp_path_factory.mktemp("tiny_reader"))


@pytest.fixture
def copy_root(tiny_root, tmp_path):
    """A private copy of sequence 2 to break."""
    root = tmp_path / "proc"
    shutil.copytree(tiny_root / "seq02", root / "seq02", ignore=shutil.ignore_patterns("packed"))
    return root


def test_reads_the_files_back(tiny_root):
    seq = open_processed_sequence(tiny_root / "seq02")
    w, h = TINY_SIZE
    cam = seq.cam_dir
    assert (seq.seq_id, seq.n_frames, seq.height, seq.width) == (2, TINY_FRAMES, h, w)
    np.testing.assert_array_equal(seq.camera, np.load(cam / "camera.npy"))
    np.testing.assert_array_equal(seq.intrinsics, np.load(cam / "camera.npy")[:4])
    assert seq.lut.dtype == np.int64 and seq.lut.shape == (h, w)
    assert seq.row_poses.shape == (TINY_FRAMES, h, 6) and seq.row_imu.shape == (TINY_FRAMES, h, 6)
    np.testing.assert_array_equal(seq.row_poses, np.load(cam / "pose_cam1_v1.npy"))
    assert seq.pose_w_cam1.shape == (TINY_FRAMES, 8)
    np.testing.assert_array_equal(seq.pose_w_cam1[:, 0], np.arange(TINY_FRAMES))
    img = seq.image(3)
    assert img.dtype == np.uint8 and img.shape == (h, w)
    assert seq.image_gs(3).shape == (h, w)
    depth, flow = seq.depth(3), seq.flow(3)
    assert depth.dtype == np.float32 and flow.shape == (h, w, 2)
    np.testing.assert_array_equal(flow, np.load(cam / "flows_rs2gs" / "3.npy"))
    # unknown depth -> unknown flow (NaN) in the fixture
    np.testing.assert_array_equal(np.isnan(depth), np.isnan(flow).any(-1))
    with pytest.raises(IndexError, match="out of range"):
        seq.image(TINY_FRAMES)


def test_folder_names_padded_or_not(tiny_root, tmp_path):
    assert list(find_processed_sequences(tiny_root)) == [1, 2, 7]
    os.symlink(tiny_root / "seq02", tmp_path / "seq2")
    assert find_processed_sequences(tmp_path) == {2: tmp_path / "seq2"}
    assert open_processed_sequence(tmp_path / "seq2").seq_id == 2
    os.symlink(tiny_root / "seq02", tmp_path / "seq02")
    with pytest.raises(ProcessedFormatError, match="two folders for sequence 2: seq02 and seq2"):
        find_processed_sequences(tmp_path)


def test_missing_folder_names_the_command(tmp_path):
    with pytest.raises(ProcessedFormatError, match="does not exist") as err:
        find_processed_sequences(tmp_path / "nothing")
    assert "python -m src.prepare raw_dir=" in str(err.value)
    with pytest.raises(ProcessedFormatError, match="no sequence folder"):
        find_processed_sequences(tmp_path)


def test_missing_frames_are_listed(copy_root):
    (copy_root / "seq02/cam1/depth/4.npy").unlink()
    (copy_root / "seq02/cam1/depth/7.npy").unlink()
    with pytest.raises(
        ProcessedFormatError, match=r"depth: 2 of 10 frames missing: 4\.npy, 7\.npy"
    ):
        open_processed_sequence(copy_root / "seq02")


@pytest.mark.parametrize(
    ("name", "bad", "message"),
    [
        ("v1_lut.npy", None, r"v1_lut\.npy: missing file"),
        (
            "imu_cam1_v1.npy",
            np.zeros((3, 64, 6)),
            r"imu_cam1_v1\.npy: 3 frames, but pose_cam1_v1\.npy has 10",
        ),
        (
            "pose_cam1_v1.npy",
            np.zeros((10, 32, 6)),
            r"pose_cam1_v1\.npy: array must have shape \(\*, 64, 6\)",
        ),
        ("camera.npy", np.zeros(4), r"camera\.npy: array must have shape \(5,\)"),
        ("v1_lut.npy", np.full((64, 64), 64), r"scan lines must lie in 0\.\.63"),
    ],
)
def test_bad_arrays_name_the_file(copy_root, name, bad, message):
    path = copy_root / "seq02/cam1" / name
    if bad is None:
        path.unlink()
    else:
        np.save(path, bad)
    with pytest.raises(ProcessedFormatError, match=message):
        open_processed_sequence(copy_root / "seq02")


def test_bad_pose_text_names_the_line(copy_root):
    path = copy_root / "seq02/cam1/pose_w_cam1.txt"
    lines = path.read_text().splitlines()
    lines[4] = "4,0,0,0"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ProcessedFormatError, match=r"pose_w_cam1\.txt:5: must hold 8"):
        open_processed_sequence(copy_root / "seq02")


def test_bad_frame_file_names_it(copy_root):
    np.save(copy_root / "seq02/cam1/flows_rs2gs/2.npy", np.zeros((64, 64)))
    seq = open_processed_sequence(copy_root / "seq02")
    with pytest.raises(ProcessedFormatError, match=r"flows_rs2gs/2\.npy: array must have shape"):
        seq.flow(2)


def test_pack_is_written_once_and_rebuilt_on_change(copy_root, tmp_path):
    seq = open_processed_sequence(copy_root / "seq02")
    pack = seq.pack(tmp_path / "cache", progress=False)
    for i in (0, 9):
        np.testing.assert_array_equal(pack.images[i], seq.image(i))
        np.testing.assert_array_equal(pack.depth[i], seq.depth(i))
        np.testing.assert_array_equal(pack.flow[i], seq.flow(i))
    assert isinstance(pack.images, np.memmap)
    stamp = pack.paths["flow"].stat().st_mtime_ns
    again = seq.pack(tmp_path / "cache", progress=False)
    assert again.paths["flow"].stat().st_mtime_ns == stamp  # reused
    # pickling (DataLoader workers, ddp_spawn) sends paths, not mapped arrays
    clone = pickle.loads(pickle.dumps(pack))
    assert clone._maps == {}
    np.testing.assert_array_equal(clone.flow[9], seq.flow(9))
    # a rewritten source frame invalidates the pack
    new = np.full((64, 64, 2), 1.5, np.float32)
    np.save(copy_root / "seq02/cam1/flows_rs2gs/5.npy", new)
    rebuilt = seq.pack(tmp_path / "cache", progress=False)
    np.testing.assert_array_equal(rebuilt.flow[5], new)
    assert not any(p.name.startswith(".") for p in (tmp_path / "cache" / "seq02").iterdir())


def test_row_delay_from_prepare_meta_or_the_authors_timing(copy_root):
    import json

    seq = open_processed_sequence(copy_root / "seq02")
    h = seq.height
    meta = seq.cam_dir / "prepare_meta.json"
    assert seq.row_delay_s == pytest.approx(0.030 / (h - 1), rel=1e-12)  # synthetic: 30 ms readout
    meta.write_text(json.dumps({"row_delay_s": 1.5e-4}))
    assert open_processed_sequence(copy_root / "seq02").row_delay_s == 1.5e-4
    # the authors' set has no meta file: their scripts' TUM-RS timing, 29.4737 us x 1023 / (H - 1)
    meta.unlink()
    assert open_processed_sequence(copy_root / "seq02").row_delay_s == pytest.approx(
        29.4737e-6 * 1023 / (h - 1), rel=1e-12
    )
    # a meta file without the key (an old cache) is refused with the way out, never guessed
    meta.write_text(json.dumps({"raw": {"row_delay_s": 3e-5}}))
    with pytest.raises(
        ProcessedFormatError, match=r"prepare_meta.json: no valid row_delay_s.*rerun"
    ):
        _ = open_processed_sequence(copy_root / "seq02").row_delay_s


def test_every_writer_writes_the_one_layout(tiny_root, tmp_path):
    """The synthetic sets (written through SequenceWriter) hold exactly the files of
    src.formats.processed, in its shapes, and docs/formats.md lists the same names."""
    from pathlib import Path

    from src.data.prepare.writer import SequenceWriter
    from src.formats.processed import (
        CAM_DIR,
        FRAME_FILES,
        META_FILE,
        SEQUENCE_FILES,
        SPEC_FRAME_KINDS,
        frame_file,
    )

    w, h = TINY_SIZE
    dims = {"n": TINY_FRAMES, "H": h, "W": w}
    cam = tiny_root / "seq02" / CAM_DIR
    want = {META_FILE, *(f.name for f in SEQUENCE_FILES.values())}
    want |= {frame_file(k, i) for k in SPEC_FRAME_KINDS for i in range(TINY_FRAMES)}
    got = {
        str(p.relative_to(cam))
        for p in cam.rglob("*")
        if p.is_file() and "packed" not in p.relative_to(cam).parts
    }
    assert got == want
    for role, spec in SEQUENCE_FILES.items():
        if spec.dtype != "text":
            shape = tuple(d if isinstance(d, int) else dims[d] for d in spec.shape)
            assert np.load(cam / spec.name).shape == shape, role
    seq = open_processed_sequence(tiny_root / "seq02")
    assert seq.flow(0).shape == (h, w, FRAME_FILES["flows_rs2gs"].shape[-1])
    assert not seq.has_frames("flows_rs2gs_cv")  # the synthetic sets have only the spec's kinds
    with pytest.raises(ProcessedFormatError, match=r"flows_rs2gs_cv: missing folder"):
        open_processed_sequence(tiny_root / "seq02", (*SPEC_FRAME_KINDS, "flows_rs2gs_cv"))
    with pytest.raises(ValueError, match="must hold images_gs"):
        SequenceWriter(tmp_path, 1, kinds=("images", "depth"))
    # the docs' listing of seqN/cam1/ names the same files
    docs = (Path(__file__).resolve().parents[2] / "docs" / "formats.md").read_text()
    listed = set()
    for line in docs.splitlines():
        if line.startswith(f"seqN/{CAM_DIR}/"):
            listed.add(line.split()[0].removeprefix(f"seqN/{CAM_DIR}/"))
    assert listed == {f.name for f in SEQUENCE_FILES.values()} | {
        f"{k}/<i>{FRAME_FILES[k].name}" for k in SPEC_FRAME_KINDS
    }


def test_a_folder_without_its_meta_warns_once_of_the_timing_assumed(copy_root, tmp_path, caplog):
    """The authors' TUM-RS timing is never taken in silence: a warning names the folder and the
    timing assumed, once per folder however often it is opened."""
    import logging

    other = tmp_path / "other"
    shutil.copytree(copy_root / "seq02", other / "seq02")
    for root in (copy_root, other):
        (root / "seq02" / "cam1" / "prepare_meta.json").unlink()
    with caplog.at_level(logging.WARNING, logger="src.data.processed"):
        for _ in range(3):
            for root in (copy_root, other):
                seq = open_processed_sequence(root / "seq02")
                assert seq.row_delay_s == pytest.approx(29.4737e-6 * 1023 / (seq.height - 1))
    warned = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warned) == 2, [r.getMessage() for r in warned]
    h = seq.height
    for rec, root in zip(warned, (copy_root, other), strict=True):
        msg = rec.getMessage()
        assert msg.startswith(f"{root / 'seq02' / 'cam1'}: no prepare_meta.json"), msg
        assert f"row_delay_s={29.4737e-6 * 1023 / (h - 1) * 1e6:.4f} us" in msg
        assert "1024 raw rows of 29.4737 us: 30.15 ms" in msg
