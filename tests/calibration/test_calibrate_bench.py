"""``python -m src.bench target=calibrate`` on a small recording: every stage timed, the shares
adding up, the baselines (method=gyro, method=network) measured in the same run, the goal judged."""

from __future__ import annotations

import pytest

from src.bench import run_benchmark
from tests.conftest import compose_config


# slow (12 s; pytest -m slow runs it)
@pytest.mark.slow
def test_calibrate_benchmark_times_the_calibration_and_its_baselines(tmp_path):
    cfg = compose_config(
        "bench",
        [
            "target=calibrate",
            f"target.raw_dir={tmp_path / 'raw'}",
            "target.sim.frames=24",
            "target.sim.raw_resolution=[320,256]",
            "target.sim.preset=rotation",
            "target.network_frames=2",
            "target.goal_s=1.0e-3",
            f"target.results_dir={tmp_path / 'results'}",
            # a real clip that cannot be opened is reported as such (no real clip is timed)
            f"target.real.karma.input={tmp_path / 'none.mp4'}",
            f"target.real.phone.input={tmp_path / 'none'}",
        ],
        output_dir=tmp_path / "bench",
    )
    res = run_benchmark(cfg)["results"]
    assert res["frames"] == 24 and res["raw_resolution"] == "320x256" and res["threads"] == 1
    cal = res["calibrate"]
    assert sum(cal["share"].values()) == pytest.approx(
        sum(cal["stages_s"].values()) / cal["seconds"]
    )
    assert 0.5 < sum(cal["share"].values()) <= 1.0 + 1e-9  # the stages are most of the run
    gyro = res["correct_gyro"]
    assert gyro["seconds_per_frame"] == pytest.approx(gyro["seconds"] / 24)
    assert cal["x_correct_gyro"] == pytest.approx(cal["seconds"] / gyro["seconds"])
    assert res["check"]["frames"] <= 24 and res["check"]["seconds"] > 0
    assert res["correct_network"]["frames"] == 2 and res["correct_network"]["seconds"] > 0
    assert res["goal"] == {"seconds": 1.0e-3, "met": False}
    assert "not_measured" in res["real"]["karma"] and "not_measured" in res["real"]["phone"]
    md = (tmp_path / "results" / "calibrate_bench.md").read_text()
    row = f"| simulated 320x256 | 24 | {cal['seconds']:.1f} | {gyro['seconds']:.1f} | "
    assert row in md and "| karma | - | not measured: " in md
