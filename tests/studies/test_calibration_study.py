"""The calibration study's real-clip section (``src.studies.calibration_study``) on a simulated
video + .gcsv standing in for the real clip: the offset per window, the readout or its refusal,
and the quality without truth with the stated and the estimated timing, read back on a rerun."""

from __future__ import annotations

import re

from omegaconf import OmegaConf

from src.calibration.run import calib_options
from src.sim import record_dataset
from src.studies.calibration_study import _real_clip


def test_real_clip_section_reports_offsets_and_quality(tmp_path):
    seq = record_dataset(tmp_path / "raw", seqs=(1,), frames=24, seed=4, preset="rotation",
                         raw_resolution=(320, 256), fmt="gcsv", progress=False,
                         imu={"time_offset_s": 0.006, "time_offset_known": False})[0]  # fmt: skip
    cfg = OmegaConf.create({"real": {"input": str(seq / "seq1.gcsv"),
                                     "open": {"lens": str(seq / "lens.json")}}})  # fmt: skip
    work = tmp_path / "work"
    work.mkdir()
    lines = _real_clip(cfg, work, calib_options({}))
    text = "\n".join(lines)
    assert lines[0].endswith("seq1.gcsv`: 24 frames.")
    offset = re.search(r"- offset ([+-][\d.]+) \+- ([\d.]+) ms", text)
    assert offset and abs(float(offset.group(1)) - 6.0) < 3 * max(float(offset.group(2)), 0.3)
    stated = re.search(r"- stated \(offset \+0\.00 ms, readout 30\.15 ms, 24 frames, 23 pairs\): "
                       r"gyro residual ([\d.]+) px", text)  # fmt: skip
    estimate = re.search(r"- estimate \(offset ([+-][\d.]+) ms, .*?gyro residual ([\d.]+) px", text)
    assert stated and estimate and float(estimate.group(1)) == float(offset.group(1))
    assert float(estimate.group(2)) < float(stated.group(1))  # the estimate explains the tracks
    readout = r"- readout [\d.]+ \+- [\d.]+ ms \(stated: 30\.15 ms, frame_readout_time"
    assert re.search(readout, text)
    assert "- stated minus estimate, gyro residual per pair: median +" in text
    kept = sorted(p.name for p in work.glob("real_quality_*.json"))
    assert kept == ["real_quality_estimate.json", "real_quality_stated.json"]
    assert re.search(r"- calibrated in [\d.]+ s \(read [\d.]+, track .* goal <= 60 s (met|MISSED)",
                     text)  # fmt: skip
    timed = re.compile(r"- calibrated in ")
    again = _real_clip(cfg, work, calib_options({}))  # the runs are read back (not the time)
    assert [x for x in again if not timed.match(x)] == [x for x in lines if not timed.match(x)]
