"""``python -m src.report`` on a fake multirun folder made here."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest
import yaml

from src.report import ReportError, main, method_label, verification_table

POSE = "src.models.pose_module.RsPoseLitModule"


def _job(root: Path, num: int, sensors: str | None, metrics: dict, velocity: bool = False) -> None:
    job = root / str(num)
    (job / ".hydra").mkdir(parents=True)
    net = (
        "src.models.components.velocitynet.VelocityNet"
        if velocity
        else "src.models.components.rsposenet.RsPoseNet"
    )
    model = {"_target_": POSE, "sensors": "none" if velocity else sensors, "net": {"_target_": net}}
    (job / ".hydra" / "config.yaml").write_text(
        yaml.safe_dump({"model": model, "task_name": "train"})
    )
    ov = (
        ["experiment=paper_smarsc"]
        if velocity
        else [f"model.sensors={sensors}", "experiment=paper_rsposenet"]
    )
    (job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(ov))
    (job / "metrics.json").write_text(json.dumps(metrics))


def _metrics(e2: float, r2: float, e7: float, r7: float) -> dict:
    return {
        "test/seq02/epe": e2,
        "test/seq02/ratio": r2,
        "test/seq02/epe_input": 5.738,
        "test/seq07/epe": e7,
        "test/seq07/ratio": r7,
        "test/seq07/epe_input": 6.593,
        "test/epe_input": 6.2,
    }


@pytest.fixture
def multirun(tmp_path: Path) -> Path:
    root = tmp_path / "multiruns" / "2026-01-01_00-00-00"
    _job(root, 0, "none", _metrics(2.327, 0.931, 1.802, 0.856))
    _job(root, 1, "acc", _metrics(2.939, 0.904, 1.958, 0.861))
    _job(root, 2, "gyr", _metrics(0.977, 1.0, 0.896, 0.960))
    _job(root, 3, "full", _metrics(0.937, 0.993, 0.746, 0.959))
    _job(root, 4, "full", _metrics(0.941, 0.993, 0.750, 0.959))  # a second seed: averaged
    _job(root, 5, None, _metrics(2.599, 0.904, 2.267, 0.865), velocity=True)
    (root / "6").mkdir()  # a job that did not finish: ignored
    return root


def test_ablation_table_from_multirun(multirun: Path, capsys):
    written = main([str(multirun)])
    md = (multirun / "ablation.md").read_text().splitlines()
    assert md[0] == "| Seq. | | Input | SMARSC | None | Acc. | Gyr. | Full |"
    # Full has two jobs (seeds): mean ± sample standard deviation
    assert md[2] == "| 02 | EPE | 5.738 | 2.599 | 2.327 | 2.939 | 0.977 | **0.939** ± 0.003 |"
    assert md[3] == "| | Ratio | - | 90.4% | 93.1% | 90.4% | **100.0%** | 99.3% ± 0.0% |"
    assert md[4] == "| 07 | EPE | 6.593 | 2.267 | 1.802 | 1.958 | 0.896 | **0.748** ± 0.003 |"
    assert "Full: 2" in md[-1] and "mean ± sample standard deviation" in md[-1]
    csv = (multirun / "ablation.csv").read_text().splitlines()
    assert csv[0] == "seq,metric,input,SMARSC,None,Acc.,Gyr.,Full"
    assert csv[1] == "02,epe,5.738,2.599,2.327,2.939,0.977,0.939"
    from src.report import ablation_table, find_jobs

    t = ablation_table(find_jobs(multirun))
    assert t["epe_std"]["Full"][7] == pytest.approx(0.004 / 2**0.5)  # |0.746 - 0.750| / sqrt(2)
    assert t["epe_std"]["Gyr."][2] != t["epe_std"]["Gyr."][2]  # one job: NaN, not 0
    img = cv2.imread(str(written["ablation.png"]))
    assert img is not None and img.shape[0] > 100
    assert "| 02 | EPE |" in capsys.readouterr().out


def test_eval_jobs_are_named_by_their_pose_checkpoint(tmp_path: Path):
    train = tmp_path / "train"
    _job(train, 0, "gyr", {})
    ckpt = train / "0" / "checkpoints" / "last.ckpt"
    ckpt.parent.mkdir()
    ckpt.write_bytes(b"")
    evals = tmp_path / "eval_multirun"
    job = evals / "0"
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "config.yaml").write_text(yaml.safe_dump({"pose_ckpt": str(ckpt)}))
    (job / "metrics.json").write_text(json.dumps(_metrics(1.0, 0.9, 1.1, 0.8)))
    main([str(evals)])
    assert (evals / "ablation.md").read_text().splitlines()[0] == "| Seq. | | Input | Gyr. |"


def test_report_errors_name_the_folder(tmp_path: Path):
    with pytest.raises(SystemExit) as err:
        main([str(tmp_path / "nope")])
    assert err.value.code == 2
    (tmp_path / "empty").mkdir()
    from src.report import find_jobs

    with pytest.raises(ReportError, match="no finished job"):
        find_jobs(tmp_path / "empty")
    with pytest.raises(ReportError, match=r"model\.sensors='both' is not one of"):
        method_label({"model": {"sensors": "both"}})


def test_verification_table_reads_eval_and_odometry():
    verify = {
        "seq02": {"table1_input_epe_px": 5.738, "table1_cv_epe_px": 0.228},
        "seq07": {"table1_input_epe_px": 6.593, "table1_cv_epe_px": 0.3},
    }
    ev = {"test/seq02/epe": 0.937}
    od = {"rs": {"ate_rmse": 0.269}, "gs1": {"ate_rmse": 0.047}, "corrected": {"ate_rmse": 0.064}}
    t = verification_table(verify, ev, od, seq=2)
    assert t["EPE (px)"] == {"RS": 5.738, "GS1": 0.0, "GS1 const. vel.": 0.228, "GS1 pred": 0.937}
    assert t["ATE (m)"]["RS"] == 0.269 and t["ATE (m)"]["GS1 pred"] == 0.064
    assert t["ATE (m)"]["GS1 const. vel."] != t["ATE (m)"]["GS1 const. vel."]  # NaN: not measured
    od["gs1_cv"] = {"ate_rmse": 0.157}
    assert verification_table(verify, ev, od, seq=2)["ATE (m)"]["GS1 const. vel."] == 0.157
    with pytest.raises(ReportError, match="choose one with --seq N"):
        verification_table(verify)
    with pytest.raises(ReportError, match="no sequence 3"):
        verification_table(verify, seq=3)


def test_verification_files_from_cli(tmp_path: Path):
    vp = tmp_path / "verify_report.json"
    vp.write_text(json.dumps({"seq02": {"table1_input_epe_px": 5.5, "table1_cv_epe_px": 0.25}}))
    written = main(["--verify", str(vp), "--out", str(tmp_path / "rep")])
    md = written["verification.md"].read_text().splitlines()
    assert md[0] == "| Images | RS | GS1 | GS1 const. vel. | GS1 pred |"
    assert md[2] == "| EPE (px) | 5.500 | 0.000 | 0.250 | - |"
    assert written["verification.csv"].read_text().splitlines()[1] == "EPE (px),5.5,0,0.25,"
