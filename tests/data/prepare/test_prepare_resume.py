"""Interrupted and rerun, the pipeline finishes without redoing finished frames and the result is
byte-identical to an uninterrupted run (checksums of every file)."""

from __future__ import annotations

import numpy as np
import pytest

from src.data.prepare import prepare_dataset
from src.data.prepare.pipeline import FrameProcessor
from src.data.prepare.writer import SequenceWriter

SIZE = (320, 256)


class Interrupt(KeyboardInterrupt):
    """Stands for Ctrl-C / a kill arriving in the middle of a frame."""


def test_interrupted_run_resumes_to_identical_output(
    sim_raw, sim_processed, tmp_path, monkeypatch, checksums
):
    out = tmp_path / "out"
    real_save = np.save
    calls = {"n": 0}

    def save_then_die(file, arr, *a, **kw):
        # die inside frame 2's depth file (frames 0-1 done, frame 2's RS image written)
        calls["n"] += 1
        if getattr(file, "name", "").endswith(".2.npy.tmp-" + str(__import__("os").getpid())):
            file.write(b"\x93NUMPY half")
            raise Interrupt
        return real_save(file, arr, *a, **kw)

    monkeypatch.setattr(np, "save", save_then_die)
    with pytest.raises(Interrupt):
        prepare_dataset(sim_raw, out, resolution=SIZE, progress=False)
    monkeypatch.setattr(np, "save", real_save)
    cam = out / "seq01" / "cam1"
    writer = SequenceWriter(out, 1)
    assert [writer.frame_done(i) for i in range(5)] == [True, True, False, False, False]
    assert (cam / "images" / "2.png").is_file() and not (cam / "depth" / "2.npy").exists()
    assert not list(cam.rglob(".*tmp-*"))  # the half-written temp file was removed

    processed = []
    real_front = FrameProcessor.front

    def counting(self, raw_rs, raw_gs0):
        processed.append(1)
        return real_front(self, raw_rs, raw_gs0)

    monkeypatch.setattr(FrameProcessor, "front", counting)
    summary = prepare_dataset(sim_raw, out, resolution=SIZE, progress=False)[1]
    assert len(processed) == 3  # frames 2, 3, 4 only
    assert summary.frames_resumed == 2 and summary.frames_written == 3
    assert checksums(out) == checksums(sim_processed)
