"""Real Hydra multiruns of `python -m src.train` on tiny data: separate jobs, separate runs.

The DDP case checks the known Hydra + Lightning pitfall: Lightning starts the extra ranks by
re-running the command line, which in a multirun would re-run the whole sweep
(`src.utils.hydra_ddp`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from src.data.processed import find_processed_sequences, open_processed_sequence
from tests.models.tiny_data import write_tiny
from tests.tiny_runs import job_dirs, run_train, tiny_args


def input_epe(job: Path, seq_id: int = 2) -> float:
    """The test sequence's input EPE from its files (mean over frames of the mean |flow| over
    the pixels with a known flow), independently of the training code."""
    root = yaml.safe_load((job / ".hydra" / "config.yaml").read_text())["data"]["root"]
    seq = open_processed_sequence(find_processed_sequences(root)[seq_id])
    per_frame = []
    for i in range(seq.n_frames):
        flow = seq.flow(i).astype(np.float64)
        per_frame.append(np.linalg.norm(flow[np.isfinite(flow).all(-1)], axis=-1).mean())
    return float(np.mean(per_frame))


def check_job_metrics(job: Path) -> dict:
    """A finished job's metrics.json: its own numbers, consistent with its test data."""
    metrics = json.loads((job / "metrics.json").read_text())
    expected_input = input_epe(job)
    assert expected_input > 0.1  # the tiny data has RS motion
    assert metrics["test/epe_input"] == pytest.approx(expected_input, rel=1e-5)
    assert metrics["test/seq02/epe_input"] == pytest.approx(expected_input, rel=1e-5)
    # sequence 2 is the only test sequence: its numbers are the test set's
    assert metrics["test/seq02/epe"] == pytest.approx(metrics["test/epe"], rel=1e-6)
    assert math.isfinite(metrics["val/epe"]) and metrics["test/epe"] > 0
    assert 0.0 <= metrics["test/ratio"] <= 1.0
    return metrics


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory) -> Path:
    return write_tiny(tmp_path_factory.mktemp("multirun_data"), seqs=(1, 2), n_frames=8)


def test_two_job_multirun_gives_two_separate_runs(tiny_multirun):
    jobs = job_dirs(tiny_multirun)
    # named by what differs between the jobs, not by the fixed overrides (data.root, ...)
    assert [j.name for j in jobs] == ["0_model.sensors-none", "1_model.sensors-full"]
    sensors, run_ids = [], []
    for job in jobs:
        check_job_metrics(job)
        assert (job / "checkpoints" / "last.ckpt").is_file()
        (offline_run,) = (job / "wandb").glob("offline-run-*")
        run_ids.append(offline_run.name.rsplit("-", 1)[-1])
        sensors.append((job / ".hydra" / "overrides.yaml").read_text())
    # one wandb run per job, each holding its own job's overrides
    assert len(set(run_ids)) == 2
    assert "model.sensors=none" in sensors[0] and "model.sensors=full" in sensors[1]


@pytest.mark.slow
def test_ddp_multirun_runs_each_job_once(tiny_root, tmp_path):
    """`trainer=ddp` (subprocess launcher, here 2 CPU ranks) inside a 2-job multirun."""
    sweep = tmp_path / "sweep"
    out = run_train(
        [
            "--multirun",
            "model.sensors=none,gyr",
            "trainer=ddp",
            "trainer.devices=2",
            "trainer.sync_batchnorm=false",
            "logger=csv",
            *tiny_args(tiny_root, sweep),
        ],
        timeout=900,
    )
    # exactly the two jobs of the sweep, each with its metrics; the second rank of each job wrote
    # no folder of its own and started no sweep of its own
    assert [j.name for j in job_dirs(sweep)] == ["0_model.sensors-none", "1_model.sensors-gyr"]
    for job in job_dirs(sweep):
        check_job_metrics(job)
        assert not (job / "0").exists()
    assert out.stdout.count("Launching 2 jobs locally") + out.stderr.count("Launching 2 jobs") == 1
