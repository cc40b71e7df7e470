"""The image-only study of ``src.report --image-only`` (src/studies/image_only.py) on real jobs
made here: None and SMARSC composed with the project's own experiments, trained for two short
epochs with the CSV logger and tested on a short simulated recording. The rows are the jobs'
metrics, the training-mean motion is computed from the jobs' data, the goal and the conclusion
follow the numbers."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import hydra
import lightning as L
import pytest
from lightning.pytorch.loggers import CSVLogger

from src.models.labels import ReportError
from src.report import main
from src.studies.image_only import IMAGE_ONLY_COLUMNS, PAPER_NONE_SHARE
from src.studies.report import find_jobs
from tests.conftest import compose_config
from tests.studies.test_beyond_gyro import _data_overrides, _record, write_job_files


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("image_only")
    _record(base, (1, 2), seed=5)
    return base


def make_fit_job(folder: Path, overrides: list[str], data_root: Path, fit: bool = True) -> Path:
    """A job folder as ``python -m src.train`` leaves it (config, overrides, metrics.json, the
    CSV logger's metrics.csv), from one epoch of one batch (``fit=False``: tested
    untrained, no CSV)."""
    args = [*overrides, *_data_overrides(data_root, (1, 2), 2), "model.train_epe=true",
            "model.log_images=0"]  # fmt: skip
    cfg = compose_config("train", args, output_dir=folder)
    dm = hydra.utils.instantiate(cfg.data)
    module = hydra.utils.instantiate(cfg.model)
    trainer = L.Trainer(default_root_dir=folder, logger=CSVLogger(folder, name="csv", version=0),
                        max_epochs=1, limit_train_batches=1, num_sanity_val_steps=0,
                        enable_progress_bar=False,
                        enable_model_summary=False, enable_checkpointing=False,
                        accelerator="cpu", devices=1)  # fmt: skip
    if fit:
        trainer.fit(module, datamodule=dm)
    else:
        dm.setup("fit")
    metrics = trainer.test(module, datamodule=dm, verbose=False)[0]
    metrics["data/train_frames"] = len(dm.splits["train"])
    return write_job_files(folder, cfg, args, metrics)


@pytest.fixture(scope="module")
def sweeps(data, tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("image_only_sweeps")
    small = ["model.backbone=resnet18", "model.backbone_weights=null", "seed=1"]
    curve = [("none", 2), ("none", 4), ("smarsc", 2), ("smarsc", 4)]
    for i, (method, frames) in enumerate(curve):  # tested untrained: rows only
        make_fit_job(base / "curve" / str(i),
                     [f"experiment=sim_table2_{method}", f"data.train_frames={frames}", *small],
                     data, fit=False)  # fmt: skip
    make_fit_job(base / "prior" / "0", ["experiment=sim_table2_none", *small], data)
    make_fit_job(base / "prior" / "1", ["experiment=sim_table2_smarsc", *small], data)
    return {"curve": base / "curve", "prior": base / "prior"}


def _rows(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_rows_goal_and_conclusion_follow_the_jobs(sweeps, tmp_path):
    out = tmp_path / "out"
    written = main([str(sweeps["curve"]), "--image-only", "--prior", str(sweeps["prior"]),
                    "--out", str(out)])  # fmt: skip
    assert set(written) == {"image_only.md", "image_only.csv", "image_only.png"}
    rows = _rows(written["image_only.csv"])
    assert list(rows[0]) == list(IMAGE_ONLY_COLUMNS)
    got = {(r["setting"], r["method"], r["train_frames"]) for r in rows}
    n = str(
        int(json.loads((sweeps["prior"] / "0" / "metrics.json").read_text())["data/train_frames"])
    )
    assert {("curve", "none", "2"), ("curve", "smarsc", "4"), ("curve", "gyro_integration", "2"),
            ("curve", "mean_motion", "4"), ("motion_prior", "none", n),
            ("motion_prior", "mean_motion", n)} <= got  # fmt: skip
    m = json.loads((sweeps["curve"] / "0" / "metrics.json").read_text())
    none2 = next(r for r in rows if r["setting"] == "curve" and r["method"] == "none"
                 and r["train_frames"] == "2")  # fmt: skip
    assert float(none2["epe"]) == pytest.approx(m["test/seq02/epe"], 1e-5)
    assert float(none2["epe_input"]) == pytest.approx(m["test/seq02/epe_input"], 1e-5)
    # the training-mean motion is a correction of its own: not the input, not gyro integration
    mean = next(r for r in rows if r["setting"] == "motion_prior" and r["method"] == "mean_motion")
    assert 0 < float(mean["epe"]) != pytest.approx(float(mean["epe_input"]), 1e-3)
    md = written["image_only.md"].read_text()
    for heading in ("## Conclusion", "## (a) Data volume", "## (b) A motion prior", "## Wall time"):
        assert heading in md
    assert "## (c)" not in md  # no cue-rich sweep given
    prior = [
        r for r in rows if r["setting"] == "motion_prior" and r["method"] in ("none", "smarsc")
    ]
    met = all(float(r["epe"]) / float(r["epe_input"]) <= PAPER_NONE_SHARE for r in prior)
    assert ("**met**" if met else "**missed**") in md.split("## (b)")[1]
    # an untrained-for-long network stays near the input: the conclusion says so, from numbers
    conclusion = md.split("## Conclusion")[1].split("##")[0]
    assert "With 2 to 4 training frames" in conclusion
    assert f"{100 * float(none2['epe']) / float(none2['epe_input']):.1f}%" in md


def test_a_job_that_is_not_image_only_is_refused(data, sweeps, tmp_path, capsys):
    bad = tmp_path / "bad"
    make_fit_job(bad / "0", ["experiment=sim_table2_gyr", "model.backbone=resnet18",
                             "model.backbone_weights=null", "seed=1"], data, fit=False)  # fmt: skip
    with pytest.raises(SystemExit) as exit_:
        main(
            [
                str(sweeps["curve"]),
                "--image-only",
                "--prior",
                str(bad),
                "--out",
                str(tmp_path / "o"),
            ]
        )
    assert exit_.value.code == 2
    assert "'gyr' is not an image-only method" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    with pytest.raises(ReportError, match="not an image-only method"):
        from src.studies.image_only import write_image_only

        write_image_only(bad, find_jobs(bad), tmp_path / "o", "cmd")
