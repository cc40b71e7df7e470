"""``python -m src.report`` on a fake multirun folder made here."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest
import yaml

from src.models.labels import ReportError, method_label
from src.report import main
from src.studies.report import verification_table
from tests.tiny_runs import job_dirs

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
    assert md[2] == "| 02 | EPE | 5.738 | 2.599 | 2.327 | 2.939 | 0.977 | **0.939 ± 0.003** |"
    assert md[3] == "| | Ratio | - | 90.4% | 93.1% | 90.4% | **100.0%** | 99.3% ± 0.0 |"
    assert md[4] == "| 07 | EPE | 6.593 | 2.267 | 1.802 | 1.958 | 0.896 | **0.748 ± 0.003** |"
    assert "Full: 2" in md[-1] and "mean ± sample standard deviation" in md[-1]
    csv = (multirun / "ablation.csv").read_text().splitlines()
    assert csv[0] == "seq,metric,input,SMARSC,None,Acc.,Gyr.,Full"
    assert csv[1] == "02,epe,5.738,2.599,2.327,2.939,0.977,0.939"
    from src.studies.report import ablation_table, find_jobs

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
    from src.studies.report import find_jobs

    with pytest.raises(ReportError, match="no finished job"):
        find_jobs(tmp_path / "empty")
    with pytest.raises(ReportError, match=r"model\.sensors='both' is not one of"):
        method_label({"model": {"sensors": "both"}})


def test_a_gyro_prior_model_has_its_own_label():
    prior = {"model": {"sensors": "full", "net": {"gyro_prior": True}}}
    assert method_label(prior) == "Gyro prior"
    assert (
        method_label({"model": {"sensors": "gyr"}}, ["model.net.gyro_prior=true"]) == "Gyro prior"
    )
    assert method_label(prior, ["model.net.gyro_prior=false"]) == "Full"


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


# ------------------------------------------------------------------------- simulated Table 2
def _read_csv(path: Path) -> list[dict[str, str]]:
    import csv

    with path.open() as f:
        return list(csv.DictReader(f))


def test_table2_from_a_real_two_job_sweep(tiny_multirun, tmp_path):
    """CSV rows and Markdown numbers of `--table2` are the jobs' own metrics.json values."""
    written = main([str(tiny_multirun), "--table2", "--out", str(tmp_path)])
    rows = _read_csv(written["sim_table2.csv"])
    assert list(rows[0]) == ["method", "seq", "seed", "epe", "epe_input", "ratio", "overrides"]
    assert [(r["method"], r["seq"], r["seed"]) for r in rows] == [
        ("none", "2", "12345"),
        ("full", "2", "12345"),
        ("gyro_integration", "2", "12345"),
    ]
    jobs = {r["method"]: r for r in rows}
    m_none = json.loads((job_dirs(tiny_multirun)[0] / "metrics.json").read_text())
    m_full = json.loads((job_dirs(tiny_multirun)[1] / "metrics.json").read_text())
    assert float(jobs["none"]["epe"]) == pytest.approx(m_none["test/seq02/epe"], rel=1e-5)
    assert float(jobs["full"]["ratio"]) == pytest.approx(m_full["test/seq02/ratio"], rel=1e-5)
    # gyro integration: the same frames in every pose job; taken from the first (None)
    assert float(jobs["gyro_integration"]["epe"]) == pytest.approx(
        m_full["test/seq02/gyro_integration/epe"], rel=1e-5
    )
    assert m_none["test/seq02/gyro_integration/epe"] == m_full["test/seq02/gyro_integration/epe"]
    assert "model.sensors=none" in jobs["none"]["overrides"]
    assert "'data.test_seqs=[2]'" in jobs["none"]["overrides"]  # quoted for a shell
    md = written["sim_table2.md"].read_text()
    assert f"| 02 | EPE | {m_none['test/seq02/epe_input']:.3f} |" in md
    assert f"{m_full['test/seq02/epe']:.3f}" in md and f"{m_none['test/seq02/epe']:.3f}" in md
    assert "Gyro integration" in md and "wall time" in md
    assert "Commit(s) of the jobs: `" in md and "unknown" not in md.split("Commit(s)")[1][:60]
    img = cv2.imread(str(written["sim_table2.png"]))
    assert img is not None and img.shape[0] > 100


def test_table2_refuses_a_folder_that_is_not_a_training_sweep(multirun, tmp_path):
    # a job without a seed in its config is not a Table 2 job
    with pytest.raises(ReportError, match=r"the job has no seed"):
        from src.studies.report import write_table2

        write_table2(multirun, tmp_path)


@pytest.mark.slow
def test_table2_overrides_replay_the_row(tiny_multirun, tmp_path):
    """`python -m src.train <overrides>` of a CSV row reproduces its EPE."""
    import shlex

    from tests.tiny_runs import run_train

    rows = _read_csv(
        main([str(tiny_multirun), "--table2", "--out", str(tmp_path)])["sim_table2.csv"]
    )
    row = next(r for r in rows if r["method"] == "full")
    run = tmp_path / "replay"
    run_train([*shlex.split(row["overrides"]), f"hydra.run.dir={run}"])
    replay = json.loads((run / "metrics.json").read_text())
    assert replay["test/seq02/epe"] == pytest.approx(float(row["epe"]), rel=1e-4)


def _table2_job(root: Path, num: int, sensors: str, seed: int, epe: float, frames: int) -> None:
    job = root / str(num)
    (job / ".hydra").mkdir(parents=True)
    model = {"_target_": POSE, "sensors": sensors, "net": {"_target_": "x.RsPoseNet"},
             "backbone": "resnet18", "backbone_weights": None}  # fmt: skip
    data = {"prepare": {"resolution": [160, 128]}}
    config = {"model": model, "data": data, "seed": seed}
    (job / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config))
    (job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump([f"seed={seed}"]))
    metrics = {
        "test/seq02/epe": epe,
        "test/seq02/epe_input": 3.0,
        "test/seq02/ratio": 0.5,
        "test/seq02/gyro_integration/epe": 0.2,
        "test/seq02/gyro_integration/ratio": 1.0,
        "data/train_frames": frames,
    }
    (job / "metrics.json").write_text(json.dumps(metrics))


def test_table2_curve_and_findings(tmp_path):
    from src.studies.report import write_table2

    main_sweep, curve = tmp_path / "main", tmp_path / "curve"
    _table2_job(main_sweep, 0, "none", 1, 2.0, 300)
    _table2_job(main_sweep, 1, "none", 2, 2.4, 300)
    _table2_job(main_sweep, 2, "gyr", 1, 0.3, 300)
    _table2_job(curve, 0, "none", 1, 2.9, 40)
    _table2_job(curve, 1, "none", 1, 2.5, 80)
    md = write_table2(main_sweep, tmp_path / "out", curve=curve)["sim_table2.md"].read_text()
    # mean +- sample std over the seeds: (2.0, 2.4) -> 2.200 +- 0.283
    assert "| 02 | EPE | 3.000 ± 0.000 | 2.200 ± 0.283 | **0.300** | 0.200 ± 0.000 |" in md
    assert "| 40 | 2.900 |" in md and "| 80 | 2.500 |" in md and "| 300 | 2.200 ± 0.283 |" in md
    assert "From 40 to 300 training frames the mean EPE stays between 2.200 and 2.900 px, " in md
    assert "73.3% to 96.7% of the input EPE (3.000 px)" in md
    assert "- None: EPE 2.200 px = 73.3% of the input" in md
    assert "11.00x the EPE of gyro integration (0.200 px), better than it on no test sequence" in md
    assert "not measured (no gyro-prior job)" in md  # nothing is claimed
    # what the sweep holds fixed is named as not measured
    assert "every pose network is a resnet18 from random weights and sees 160 x 128 images" in md


def _prior_job(root: Path, num: int, seed: int, epe: float, gyro: float, data: dict) -> None:
    job = root / str(num)
    (job / ".hydra").mkdir(parents=True)
    model = {"_target_": POSE, "sensors": "full",
             "net": {"_target_": "x.RsPoseNet", "gyro_prior": True}}  # fmt: skip
    config = {"model": model, "data": data, "seed": seed}
    (job / ".hydra" / "config.yaml").write_text(yaml.safe_dump(config))
    (job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump([f"seed={seed}"]))
    metrics = {"test/seq02/epe": epe, "test/seq02/epe_input": 3.0, "test/seq02/ratio": 1.0,
               "test/seq02/gyro_integration/epe": gyro,
               "test/seq02/gyro_integration/ratio": 1.0}  # fmt: skip
    (job / "metrics.json").write_text(json.dumps(metrics))


def test_estimated_timing_report_compares_the_two_sweeps(tmp_path):
    chain = tmp_path / "camchain-imucam.yaml"
    block = {"camera_model": "pinhole", "intrinsics": [100.0, 100.0, 80.0, 64.0],
             "distortion_model": "equidistant", "distortion_coeffs": [0.0, 0.0, 0.0, 0.0],
             "resolution": [160, 128], "timeshift_cam_imu": 0.0028,
             "line_delay": 2.4e-4}  # fmt: skip
    chain.write_text(yaml.safe_dump({"cam1": block}))
    (tmp_path / "calibration.json").write_text(json.dumps({
        "input": "raw/dataset-seq1", "timeshift_cam_imu_s": 0.0028,
        "uncertainty": {"timeshift_cam_imu_s": 0.0011}}))  # fmt: skip
    sim = {"imu": {"time_offset_s": 0.003}}
    stated, estimated = tmp_path / "stated", tmp_path / "estimated"
    _prior_job(stated, 0, 1, 0.20, 0.19, {"sim": sim})
    _prior_job(stated, 1, 2, 0.22, 0.19, {"sim": sim})
    est = {"sim": sim, "prepare": {"timing_camchain": str(chain)}}
    _prior_job(estimated, 0, 1, 0.15, 0.17, est)
    _prior_job(estimated, 1, 2, 0.17, 0.17, est)
    written = main(
        [str(stated), "--estimated-timing", str(estimated), "--out", str(tmp_path / "o")]
    )
    md = written["estimated_timing.md"].read_text()
    assert "- estimated: offset +2.800 ms, row delay 240.0000 us" in md
    assert "the simulator's true offset +3.000 ms" in md
    assert (
        f"  - written by `python -m src.calibrate input=raw/dataset-seq1 out_dir={tmp_path}`: "
        "offset +2.800 +- 1.100 ms"
    ) in md
    assert "| Gyro prior | 02 | 0.2100 ± 0.0141 (2) | 0.1600 ± 0.0141 (2) | -23.8 % |" in md
    assert "| Gyro integration | 02 | 0.1900 ± 0.0000 (2) | 0.1700 ± 0.0000 (2) | -10.5 % |" in md
    assert "stated 0.2100 vs 0.1900 px (worse); estimated 0.1600 vs 0.1700 px (better)" in md
    rows = _read_csv(written["estimated_timing.csv"])
    assert [r["method"] for r in rows] == ["gyro_integration", "gyro_prior"]
    assert float(rows[1]["epe_estimated"]) == pytest.approx(0.16)
    with pytest.raises(SystemExit) as err:  # a missing sweep folder is one error line, exit 2
        main([str(stated), "--estimated-timing", str(tmp_path / "nope")])
    assert err.value.code == 2


def test_dashboard_compares_the_runs(multirun: Path):
    """dashboard.html: one row per job with the overrides that differ and its own numbers, the
    ablation chart embedded, and the per-epoch curves of the jobs that have a CSV log."""
    import base64
    import re

    log = multirun / "3" / "csv" / "version_0"
    log.mkdir(parents=True)
    (log / "metrics.csv").write_text(
        "epoch,step,train/loss,val/epe\n0,4,0.9,\n0,4,,1.25\n1,9,0.7,\n1,9,,0.5\n"
    )
    written = main([str(multirun)])
    page = written["dashboard.html"].read_text()
    rows = re.findall(r"<tr><td>(\d)</td><td>([^<]*)</td><td>([^<]*)</td>", page)
    rsposenet = [(str(i), label, f"model.sensors={s} experiment=paper_rsposenet")
                 for i, (label, s) in enumerate([("None", "none"), ("Acc.", "acc"), ("Gyr.", "gyr"),
                                                 ("Full", "full"), ("Full", "full")])]  # fmt: skip
    assert rows == [*rsposenet, ("5", "SMARSC", "experiment=paper_smarsc")]
    assert "Shared by every job: <code></code>" in page  # no override is common to all
    # the ablation table's numbers, and its chart as the PNG the report wrote
    assert "<td>0.977</td>" in page and "<td>0.748</td>" in page  # Full: mean of two seeds
    png = base64.b64encode(written["ablation.png"].read_bytes()).decode("ascii")
    assert png in page
    # curves of job 3 (two epochs from its CSV log); the others are named as having none
    assert page.count("data:image/png;base64,") == 2
    assert "No CSV log (logger=csv) in: 0, 1, 2, 4, 5." in page
    from src.studies.dashboard import epoch_curves

    assert epoch_curves(multirun / "3") == {
        "train/loss": [(0, 0.9), (1, 0.7)],
        "val/epe": [(0, 1.25), (1, 0.5)],
    }
