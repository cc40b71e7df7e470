"""``python -m src.bench target=sim`` beside a recording of its own in ``data/sim_raw``."""

from __future__ import annotations

import math

from src.bench import run_benchmark
from src.sim import record_dataset
from tests.conftest import compose_config


def test_sim_benchmark_plans_in_its_own_folder(tmp_path, monkeypatch):
    """The first step of docs/guide/experiments.md leaves a recording in data/sim_raw (other
    settings than the benchmark's); the benchmark must neither trip over it nor touch it."""
    monkeypatch.chdir(tmp_path)
    (seq,) = record_dataset(
        "data/sim_raw", seqs=(1,), frames=2, raw_resolution=(160, 128), preset="fast",
        progress=False,
    )  # fmt: skip
    before = {p: p.stat().st_mtime_ns for p in seq.rglob("*") if p.is_file()}
    cfg = compose_config(
        "bench",
        [
            "target=sim",
            "target.resolutions=[[160,128]]",
            "target.frames=1",
            "target.workers=1",
            "target.epe_presets=[handheld]",
            "target.epe_frames=2",
            "target.epe_seqs=1",
            "target.epe_stride=16",
        ],
        output_dir=tmp_path / "bench",
    )
    res = run_benchmark(cfg)["results"]
    assert res["fps"]["160x128_1proc"] > 0
    epe = res["input_epe_px"]["handheld"]
    assert math.isfinite(epe) and epe > 0
    after = {p: p.stat().st_mtime_ns for p in seq.rglob("*") if p.is_file()}
    assert after == before
