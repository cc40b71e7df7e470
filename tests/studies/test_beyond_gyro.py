"""The beyond-gyro, error-budget and image-only tables of ``src.report`` on real jobs made here
(composed with the project's configs, tested and checkpointed in-process on a short simulated
recording): rows are the jobs' own metrics, re-evaluations reproduce them, goals are checked per
sequence and seed."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import hydra
import lightning as L
import pytest
import yaml
from omegaconf import OmegaConf

from src.data.prepare import prepare_dataset
from src.models.checkpoints import save_checkpoint
from src.models.labels import ReportError
from src.report import main
from src.sim import record_dataset
from src.studies.beyond_gyro import BEYOND_COLUMNS, write_beyond_gyro
from src.studies.report import find_jobs
from tests.conftest import compose_config


def _record(root: Path, seqs, seed: int) -> None:
    record_dataset(root / "raw", seqs=tuple(seqs), frames=6, seed=seed, raw_resolution=(320, 256),
                   progress=False)  # fmt: skip
    prepare_dataset(root / "raw", root / "processed", resolution=(160, 128), progress=False)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    base = tmp_path_factory.mktemp("beyond_gyro")
    _record(base / "table2", (1, 2), seed=3)
    _record(base / "fresh", (11,), seed=21)
    return base


def _data_overrides(root: Path, seqs, test) -> list[str]:
    return [f"data.raw_dir={root / 'raw'}", f"data.root={root / 'processed'}",
            f"data.sim.seqs=[{','.join(map(str, seqs))}]", f"data.test_seqs=[{test}]",
            "data.batch_size=4", "data.num_workers=0"]  # fmt: skip


def make_job(folder: Path, overrides: list[str], data_root: Path, tweak=None) -> Path:
    """A finished job folder as ``python -m src.train`` leaves it (its composed config and
    overrides, metrics.json of its test, checkpoints/best.ckpt), without training; ``tweak``
    changes the module's weights first."""
    args = [*overrides, *_data_overrides(data_root, (1, 2), 2)]
    cfg = compose_config("train", args, output_dir=folder)
    dm = hydra.utils.instantiate(cfg.data)
    module = hydra.utils.instantiate(cfg.model)
    if tweak is not None:
        tweak(module)
    trainer = L.Trainer(default_root_dir=folder, logger=False, enable_progress_bar=False,
                        enable_model_summary=False, accelerator="cpu", devices=1)  # fmt: skip
    metrics = trainer.test(module, datamodule=dm, verbose=False)[0]
    save_checkpoint(folder / "checkpoints" / "best.ckpt", module, camera=None)
    return write_job_files(folder, cfg, args, metrics)


def write_job_files(folder: Path, cfg, args: list[str], metrics: dict) -> Path:
    """What ``python -m src.train`` writes beside the checkpoint: ``.hydra/config.yaml`` and
    ``overrides.yaml``, ``metrics.json``."""
    config = OmegaConf.to_container(cfg, resolve=False)
    config.pop("hydra")
    (folder / ".hydra").mkdir(parents=True, exist_ok=True)
    (folder / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config))
    (folder / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(args))
    (folder / "metrics.json").write_text(json.dumps({k: float(v) for k, v in metrics.items()}))
    return folder


def _rows(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_rows_are_the_jobs_metrics_and_fresh_sequences_are_evaluated(data, tmp_path):
    sweep = tmp_path / "sweep"
    make_job(sweep / "0", ["experiment=beyond_gyro_imu_window", "seed=1"], data / "table2")
    make_job(sweep / "1", ["experiment=beyond_gyro_imu_window_causal", "seed=1"], data / "table2")
    fresh = {"raw_dir": str(data / "fresh" / "raw"), "root": str(data / "fresh" / "processed"),
             "sim": {"seqs": [11], "seed": 21}, "test_seqs": [11]}  # fmt: skip
    jobs = find_jobs(sweep)
    written = write_beyond_gyro(sweep, jobs, tmp_path / "out", "python -m src.report x",
                                fresh=fresh, committed_table2=tmp_path / "none.csv")  # fmt: skip
    rows = _rows(written["beyond_gyro.csv"])
    assert list(rows[0]) == list(BEYOND_COLUMNS)
    got = {(r["data"], r["method"], r["seq"]) for r in rows}
    assert got == {
        ("table2", "imu_window", "2"), ("table2", "imu_window_causal", "2"),
        ("table2", "gyro_integration", "2"), ("fresh", "imu_window", "11"),
        ("fresh", "imu_window_causal", "11"), ("fresh", "gyro_integration", "11"),
    }  # fmt: skip
    m0 = json.loads((sweep / "0" / "metrics.json").read_text())
    by = {(r["data"], r["method"]): r for r in rows}
    assert float(by["table2", "imu_window"]["epe"]) == pytest.approx(m0["test/seq02/epe"], 1e-5)
    assert float(by["table2", "gyro_integration"]["epe"]) == pytest.approx(
        m0["test/seq02/gyro_integration/epe"], 1e-5
    )
    assert "experiment=beyond_gyro_imu_window" in by["table2", "imu_window"]["overrides"]
    # no RsDepthNet job: that column is not measured
    assert by["table2", "imu_window"]["epe_rsdepthnet"] == ""
    # an untrained IMU-window model already adds a translation: it differs from gyro integration
    assert by["fresh", "imu_window"]["epe"] != by["fresh", "gyro_integration"]["epe"]
    md = written["beyond_gyro.md"].read_text()
    assert "## Fresh sequences of another scene seed" in md
    assert f"{float(by['table2', 'imu_window']['epe']):.3f}" in md
    assert md.count("Goal (") == 4 and ("**met**" in md or "**missed**" in md)
    assert "No committed" in md


def test_a_changed_checkpoint_is_refused(data, tmp_path, capsys):
    sweep = tmp_path / "sweep"
    job = make_job(sweep / "0", ["experiment=beyond_gyro_imu_window", "seed=1"], data / "table2")
    metrics = json.loads((job / "metrics.json").read_text())
    metrics["test/seq02/epe"] += 0.01  # the logged EPE is not the checkpoint's any more
    (job / "metrics.json").write_text(json.dumps(metrics))
    with pytest.raises(ReportError, match=r"re-evaluating checkpoints/best\.ckpt gives EPE"):
        write_beyond_gyro(sweep, find_jobs(sweep), tmp_path / "out", "cmd")
    with pytest.raises(SystemExit) as exit_:
        main([str(sweep), "--error-budget", "--out", str(tmp_path / "out")])
    assert exit_.value.code == 2 and "no RsDepthNet job" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing written


def _constant_depth(module, depth: float = 2.5) -> None:
    """An RsDepthNet that predicts ``depth`` everywhere (its last prediction layer: zero weights,
    the depth as bias; a random one predicts zeros through its ReLU)."""
    import torch

    conv = module.net.levels[-1].pred[0]
    with torch.no_grad():
        conv.weight.zero_()
        conv.bias.fill_(depth)


@pytest.mark.slow
def test_cli_with_references_error_budget_and_depth_column(data, tmp_path):
    """The gyro prior (its parts) and RsDepthNet (the second column, the error budget)."""
    sweep, refs = tmp_path / "sweep", tmp_path / "refs"
    make_job(sweep / "0", ["experiment=beyond_gyro_imu_window", "seed=1"], data / "table2")
    small = ["model.backbone_weights=null", "model.backbone=resnet18"]
    make_job(refs / "0", ["experiment=sim_table2_gyro_prior", "seed=1", *small], data / "table2")
    make_job(refs / "1", ["experiment=sim_table2_depth", "seed=1"], data / "table2",
             tweak=_constant_depth)  # fmt: skip
    out = tmp_path / "out"
    written = main([str(sweep), "--beyond-gyro", "--error-budget", "--refs", str(refs),
                    "--out", str(out)])  # fmt: skip
    rows = _rows(written["beyond_gyro.csv"])
    methods = {r["method"] for r in rows}
    assert {"gyro_prior", "gyro_prior_rotation", "gyro_prior_translation"} <= methods
    assert all(r["epe_rsdepthnet"] != "" for r in rows)
    # an untrained gyro prior is gyro integration: both parts equal it (residual and translation 0)
    by = {r["method"]: r for r in rows}
    for part in ("gyro_prior", "gyro_prior_rotation", "gyro_prior_translation"):
        assert float(by[part]["epe"]) == pytest.approx(float(by["gyro_integration"]["epe"]), 1e-4)
    budget = _rows(written["error_budget.csv"])
    b = {r["row"]: r for r in budget}
    assert float(b["true_poses"]["epe"]) == pytest.approx(0.0, abs=1e-6)
    assert float(b["gyro_recorded"]["epe"]) == pytest.approx(
        float(by["gyro_integration"]["epe"]), 1e-5
    )  # the budget's recorded-gyro row is Table 2's gyro integration
    oracle = json.loads((refs / "1" / "metrics.json").read_text())["test/seq02/oracle/epe"]
    assert float(b["true_poses"]["epe_rsdepthnet"]) == pytest.approx(oracle, 1e-4)
    assert "What it says" in written["error_budget.md"].read_text()


@pytest.mark.slow
def test_a_committed_results_row_replays_from_its_overrides(tmp_path):
    """`python -m src.train <overrides>` of docs/results/beyond_gyro.csv's first IMU-window row
    (the data recorded afresh into a temporary folder) reproduces its EPE and the gyro
    integration of the same frames."""
    import shlex

    from tests.conftest import ROOT
    from tests.tiny_runs import run_train

    path = ROOT / "docs" / "results" / "beyond_gyro.csv"
    if not path.is_file():
        pytest.skip(f"{path} is not committed yet")
    rows = _rows(path)
    row = next(r for r in rows if (r["method"], r["data"]) == ("imu_window", "table2"))
    gyro = next(r for r in rows if (r["method"], r["data"], r["seq"], r["seed"]) ==
                ("gyro_integration", "table2", row["seq"], row["seed"]))  # fmt: skip
    run = tmp_path / "replay"
    run_train([*shlex.split(row["overrides"]), f"paths.data_dir={tmp_path / 'data'}",
               f"hydra.run.dir={run}"], timeout=1800)  # fmt: skip
    replay = json.loads((run / "metrics.json").read_text())
    seq = int(row["seq"])
    assert replay[f"test/seq{seq:02d}/epe"] == pytest.approx(float(row["epe"]), rel=1e-3)
    assert replay[f"test/seq{seq:02d}/gyro_integration/epe"] == pytest.approx(
        float(gyro["epe"]), rel=1e-4
    )
