"""``python -m src.bench target=correct`` on a tiny recording (every run, every stage timed)."""

from __future__ import annotations

import pytest

from src.bench import run_benchmark
from tests.conftest import compose_config


def test_correct_benchmark_runs_every_method(tmp_path):
    cfg = compose_config(
        "bench",
        [
            "target=correct",
            f"target.raw_dir={tmp_path / 'raw'}",
            "target.sim.frames=3",
            "target.sim.raw_resolution=[160,128]",
            "target.size=[64,64]",
            "target.backbone=resnet18",
            "target.threads=2",
            "target.gyro_threads=1",
            "target.batch_size=2",
            "target.warmup_frames=1",
            "target.alone_batch=2",
            "target.alone_batches=1",
        ],
        output_dir=tmp_path / "bench",
    )
    res = run_benchmark(cfg)["results"]
    assert res["size"] == "64x64" and res["frames"] == 3
    assert res["networks_alone"]["combined"] == pytest.approx(
        1 / (1 / res["networks_alone"]["depth_net"] + 1 / res["networks_alone"]["pose_net"])
    )
    for name, stages in (
        ("torch", ("read", "undistort", "imu", "depth_net", "pose_net", "correction", "write")),
        ("onnx", ("depth_net", "pose_net")),
        ("gyro", ("read", "imu", "projection", "correction", "write")),
    ):
        assert res[name]["frames"] == 3
        assert res[name]["fps"]["total"] > 0 and all(res[name]["fps"][s] > 0 for s in stages)
        assert res[name]["x_networks_alone"] == pytest.approx(
            res[name]["fps"]["total"] / res["networks_alone"]["combined"]
        )
    assert "depth_net" not in res["gyro"]["fps"]
    # the network runs take `threads`, the gyro run `gyro_threads`
    assert (res["torch"]["threads"], res["onnx"]["threads"], res["gyro"]["threads"]) == (2, 2, 1)
    assert res["onnx_x_torch"] == pytest.approx(
        res["onnx"]["fps"]["total"] / res["torch"]["fps"]["total"]
    )
