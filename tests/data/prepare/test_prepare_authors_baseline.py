"""The per-pixel (authors'-style) baseline of the prepare benchmark does the same work as ours."""

from __future__ import annotations

import numpy as np
import pytest

from src.benchmarks.prepare import authors_style_geometry
from src.data.images import read_gray
from src.data.prepare.flow import build_flow
from src.data.prepare.pipeline import FrameProcessor, PrepareOptions
from src.data.rectify import build_rectification
from src.data.tumrs import read_sequence


def test_per_pixel_baseline_matches_the_vectorised_steps(sim_raw):
    raw = read_sequence(sim_raw / "dataset-seq1")
    proc = FrameProcessor(
        build_rectification(raw.calib, (64, 64)), build_flow({"method": "dis"}), PrepareOptions()
    )
    size = tuple(raw.calib.cam1.resolution)
    rs, _, fw, bw = proc.front(
        read_gray(raw.cam1_images[2], size), read_gray(raw.cam0_images[2], size)
    )
    v = np.arange(64)[:, None] / 63.0  # a plausible readout motion: 0.03 rad and 1 cm
    poses = np.concatenate([v * [0.01, 0.0, 0.002], v * [0.005, 0.03, -0.01]], axis=1)
    depth, flow, _, _ = proc.geometry(rs, fw, bw, poses)
    d_px, f_px = authors_style_geometry(proc, fw, bw, poses)
    known = np.isfinite(depth)
    assert known.mean() > 0.3
    # the same pixels kept (a bilinear read at a validity edge may flip a handful)
    assert (known != np.isfinite(d_px)).mean() < 0.005
    both = known & np.isfinite(d_px)
    np.testing.assert_allclose(d_px[both], depth[both], rtol=1e-9)
    np.testing.assert_allclose(f_px[both], flow[both], atol=1e-7)


# slow (13 s; pytest -m slow runs it)
@pytest.mark.slow
def test_the_benchmarks_prepare_child_runs_as_a_module(sim_raw, sim_processed, tmp_path):
    """``target=prepare``'s fresh-process run is a module (``python -m``, seen by ruff and
    import-linter): it processes the recording at the default size, as ``prepare_dataset`` does,
    and reports its timings and memory as JSON."""
    from src.benchmarks.prepare import _child_run
    from src.data.processed import open_processed_sequence

    res = _child_run(sim_raw, tmp_path / "out", 1, 1)
    assert res["frames"] == open_processed_sequence(sim_processed / "seq01").n_frames
    assert res["frames_per_s"] > 0 and res["peak_rss_mb"] > res["tracemalloc_peak_mb"] > 0
    assert set(res["step_ms_per_frame"]) and "setup" not in res["step_ms_per_frame"]
    ours = open_processed_sequence(tmp_path / "out" / "seq01")
    assert (ours.width, ours.height) == (320, 256)
