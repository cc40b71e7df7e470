"""Real Hydra multiruns of `python -m src.train` on tiny data: separate jobs, separate runs.

The DDP case checks the known Hydra + Lightning pitfall: Lightning starts the extra ranks by
re-running the command line, which in a multirun would re-run the whole sweep
(`src.utils.hydra_ddp`).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.models.tiny_data import write_tiny
from tests.tiny_runs import job_dirs, run_train, tiny_args


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory) -> Path:
    return write_tiny(tmp_path_factory.mktemp("multirun_data"), seqs=(1, 2), n_frames=8)


def test_two_job_multirun_gives_two_separate_runs(tiny_multirun):
    jobs = job_dirs(tiny_multirun)
    assert [j.name for j in jobs] == ["0", "1"]
    sensors, run_ids = [], []
    for job in jobs:
        metrics = json.loads((job / "metrics.json").read_text())
        for key in ("val/epe", "test/epe", "test/epe_input", "test/ratio", "test/seq02/epe"):
            assert metrics[key] is not None and metrics[key] >= 0, key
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
    assert [j.name for j in job_dirs(sweep)] == ["0", "1"]
    for job in job_dirs(sweep):
        assert json.loads((job / "metrics.json").read_text())["test/epe"] >= 0
        assert not (job / "0").exists()
    assert out.stdout.count("Launching 2 jobs locally") + out.stderr.count("Launching 2 jobs") == 1
