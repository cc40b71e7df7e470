"""``python -m src.bench target=rectify`` on a short simulated sequence (both methods, one run)."""

from __future__ import annotations

import numpy as np

from src.bench import run_benchmark
from tests.conftest import compose_config
from tests.evaluation.sim_data import simulated_sequence


def test_rectify_benchmark_runs_both_and_scores_true_gs1(tmp_path):
    simulated_sequence(tmp_path, frames=10)
    cfg = compose_config(
        "bench",
        [
            "target=rectify",
            f"target.data.root={tmp_path / 'processed'}",
            f"target.data.raw_dir={tmp_path / 'raw'}",
            "target.data.sim.seqs=[1]",
            "target.data.test_seqs=[1]",
            "target.frames_per_seq=4",
            "target.repeats=1",
            "target.batch_size=4",
            "target.margin=4",
        ],
        output_dir=tmp_path / "bench",
    )
    res = run_benchmark(cfg)["results"]
    assert res["gs1"] == "true" and res["frames"] == 4 and res["size"] == "160x128"
    for name in ("reference", "reference_vectorised", "ours"):
        assert res[name]["fps"] > 0
        # both corrections bring the RS image closer to the true GS1 image
        assert res[name]["psnr_inner"] > res["input"]["psnr_inner"] + 3
        assert res[name]["ssim_inner"] > res["input"]["ssim_inner"]
    assert res["reference"]["psnr"] == res["reference_vectorised"]["psnr"]
    assert np.isclose(res["speedup_vs_reference"], res["ours"]["fps"] / res["reference"]["fps"])
    assert set(res["pass"]) == {"speed>=10x", "psnr>=reference", "ssim>=reference"}
