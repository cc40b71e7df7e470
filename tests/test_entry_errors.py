"""Every entry point reports a known user error as one ``error: ...`` line, no traceback, exit 2.

Each command runs as a real subprocess on real bad input (a missing folder or checkpoint, an
invalid setting; malformed raw files are covered in-process by tests/data/prepare and
tests/data/tumrs). The processes start together and run side by side, so
the whole check costs about one process start; all but the report's are marked slow.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from src.utils.errors import USER_ERROR_EXIT
from tests.conftest import ROOT


def _cases(tmp: Path) -> dict[str, tuple[list[str], str]]:
    """name -> (arguments after ``python -m``, a regex the error line must match)."""
    (tmp / "raw").mkdir()
    run = ["extras.print_config=false"]
    return {
        "train": (
            ["src.train", f"data.root={tmp / 'no_processed'}", "data=tumrs", "trainer=cpu",
             "logger=csv", "train=true", "test=false", f"hydra.run.dir={tmp / 'train'}", *run],
            r"no_processed: processed folder does not exist .*make it with: python -m src\.prepare",
        ),
        "eval": (
            ["src.eval", f"pose_ckpt={tmp / 'missing.ckpt'}", "depth=gt",
             f"hydra.run.dir={tmp / 'eval'}", *run],
            r"pose_ckpt=.*missing\.ckpt: checkpoint file does not exist",
        ),
        "prepare_resolution": (
            ["src.prepare", f"raw_dir={tmp / 'raw'}", f"out_dir={tmp / 'processed'}",
             "resolution=[300,256]", f"hydra.run.dir={tmp / 'prepare'}", *run],
            r"resolution=\[300, 256\]: width and height must be positive multiples of 32",
        ),
        "simulate": (
            ["src.simulate", f"out_dir={tmp / 'sim'}", "raw_resolution=[1,100]",
             f"hydra.run.dir={tmp / 'simulate'}", *run],
            r"raw_resolution must be \[W, H\] with W, H >= 2, got \[1, 100\]",
        ),
        "report": (
            ["src.report", str(tmp / "no_multirun")],
            r"no_multirun: multirun folder does not exist",
        ),
        "bench": (
            ["src.bench", "target=sim", "target.resolutions=[[1,100]]",
             f"hydra.run.dir={tmp / 'bench'}"],
            r"raw_resolution must be \[W, H\] with W, H >= 2, got \[1, 100\]",
        ),
    }  # fmt: skip


def _run(tmp: Path, names) -> dict[str, tuple[subprocess.CompletedProcess, str, Path]]:
    """Start the named cases side by side; wait for all."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "HYDRA_FULL_ERROR": "0"}
    cases = _cases(tmp)
    procs = {
        name: (
            subprocess.Popen(
                [sys.executable, "-m", *cases[name][0]],
                cwd=ROOT,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            ),
            cases[name][1],
        )
        for name in names
    }
    out = {}
    for name, (proc, pattern) in procs.items():
        stdout, stderr = proc.communicate(timeout=600)
        out[name] = (subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr),
                     pattern, tmp)  # fmt: skip
    return out


# the entry points that start Lightning, Hydra and torch take ~10 s each (more on a busy machine):
# together they are a slow test; the report (argparse) keeps the check in the fast suite
HEAVY = ["train", "eval", "prepare_resolution", "simulate", "bench"]


@pytest.fixture(scope="module")
def heavy(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("entry_errors"), HEAVY)


def _check(res: subprocess.CompletedProcess, pattern: str) -> None:
    assert res.returncode == USER_ERROR_EXIT, (res.returncode, res.stderr[-3000:])
    errors = [line for line in res.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1, res.stderr[-3000:]
    assert re.search(pattern, errors[0]), errors[0]
    assert "Traceback" not in res.stderr + res.stdout


def test_report_user_error_is_one_line_without_traceback(tmp_path):
    res, pattern, tmp = _run(tmp_path, ["report"])["report"]
    _check(res, pattern)
    assert not (tmp / "no_multirun").exists()  # the report makes no folder it cannot fill


@pytest.mark.slow
@pytest.mark.parametrize("name", HEAVY)
def test_user_error_is_one_line_without_traceback(heavy, name):
    res, pattern, _ = heavy[name]
    _check(res, pattern)


@pytest.mark.slow
def test_nothing_was_made_before_the_refusal(heavy):
    tmp = heavy["prepare_resolution"][2]
    assert not (tmp / "processed").exists()  # resolution refused before any work
    assert not (tmp / "sim").exists()  # simulator settings refused before anything is written


# a misspelt key, group or group option on each Hydra entry point (and the report's argparse):
# one error line naming the closest known name, exit 2, before any work
TYPOS = {
    "train_key": (["src.train", "model.backbon=resnet18"],
                  r"^error: unknown option 'model\.backbon'; did you mean 'model\.backbone'\?$"),
    "train_group": (["src.train", "experimnt=quickstart"],
                    r"^error: unknown option 'experimnt'; did you mean 'experiment'\?$"),
    "train_option": (["src.train", "experiment=paper_ablation_gyro"],
                     r"^error: unknown option experiment=paper_ablation_gyro; the closest of the "
                     r"\d+ options: paper_ablation_gyr, paper_ablation_\w+, paper_ablation_\w+$"),
    "train_sweep": (["src.train", "--multirun", "sweep=imu_ablations"],
                    r"^error: unknown option sweep=imu_ablations; .*: imu_ablation"),
    "train_plus": (["src.train", "+extras.print_confg=false"],
                   r"^error: unknown option 'extras\.print_confg'; did you mean "
                   r"'extras\.print_config'\?$"),
    "search_list": (["src.train", "hparams_search=rsposenet_optuna",
                     "model.phases=[{loss: pose, epochs: 1, lr: 1e-3}]"],
                    r"^error: model\.phases=.* replaces model\.phases\.0\.lr, which the sweep "
                    r"varies"),
    "sweep_fixed": (["src.train", "--multirun", "sweep=quick_imu_ablation", "model.sensors=full"],
                    r"^error: model\.sensors=full replaces model\.sensors, which the sweep varies"),
    "eval_key": (["src.eval", "pose_ckpts=x"],
                 r"^error: unknown option 'pose_ckpts'; did you mean 'pose_ckpt'\?$"),
    "report": (["src.report", "logs", "--tabel2"],
               r"^error: unknown option '--tabel2'; did you mean '--table2'\?$"),
    "prepare_key": (["src.prepare", "resolutoin=[160,128]"],
                    r"^error: unknown option 'resolutoin'; did you mean 'resolution'\?$"),
    "correct_key": (["src.correct", "methd=gyro"],
                    r"^error: unknown option 'methd'; did you mean 'method'\?$"),
    "correct_plus": (["src.correct", "+methd=gyro"],
                     r"^error: unknown option 'methd'; did you mean 'method'\?$"),
    "calibrate_key": (["src.calibrate", "out_dri=x"],
                      r"^error: unknown option 'out_dri'; did you mean 'out_dir'\?$"),
    "simulate_key": (["src.simulate", "frams=3"],
                     r"^error: unknown option 'frams'; did you mean 'frames'\?$"),
    "export_key": (["src.export", "formt=onnx"],
                   r"^error: unknown option 'formt'; did you mean 'format'\?$"),
    "bench_option": (["src.bench", "target=simm"], r"^error: unknown option target=simm; .*: sim"),
}  # fmt: skip
# in the fast suite: the train and report cases (a few seconds, side by side)
FAST_TYPOS = ["train_key", "train_option", "search_list", "report"]
# src.prepare, src.simulate and src.bench import their task's modules before main() runs:
# slower to refuse
BEFORE_TORCH = [*FAST_TYPOS, "train_group", "train_plus", "sweep_fixed", "eval_key",
                "correct_key", "correct_plus", "calibrate_key", "export_key"]  # fmt: skip


def _run_typos(names, tmp: Path) -> dict[str, subprocess.CompletedProcess]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "HYDRA_FULL_ERROR": "0"}
    procs = {
        name: subprocess.Popen(
            [
                sys.executable,
                "-X",
                "importtime",
                "-m",
                *TYPOS[name][0],
                *([f"hydra.run.dir={tmp / name}"] if TYPOS[name][0][0] != "src.report" else []),
            ],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in names
    }
    out = {}
    for name, p in procs.items():
        stdout, stderr = p.communicate(timeout=600)
        out[name] = subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr)
    return out


def _check_typo(name: str, res: subprocess.CompletedProcess, tmp: Path) -> None:
    imports = [line for line in res.stderr.splitlines() if line.startswith("import time:")]
    lines = [line for line in res.stderr.splitlines() if not line.startswith("import time:")]
    assert res.returncode == USER_ERROR_EXIT, (name, res.returncode, lines[-20:])
    errors = [line for line in lines if "error" in line.lower()]
    assert len(errors) == 1 and re.search(TYPOS[name][1], errors[0]), (name, errors)
    assert "+" not in errors[0].split("did you mean")[-1]  # never Hydra's "+key" advice
    assert not (tmp / name).exists()  # nothing written
    if name in BEFORE_TORCH:  # refused before the heavy imports (python -X importtime)
        assert not [i for i in imports if i.rstrip().endswith("| torch")], name


def test_typos_name_the_closest_option_before_torch(tmp_path):
    for name, res in _run_typos(FAST_TYPOS, tmp_path).items():
        _check_typo(name, res, tmp_path)


@pytest.mark.slow
def test_typos_of_every_entry_point(tmp_path):
    slow = [n for n in TYPOS if n not in FAST_TYPOS]
    for name, res in _run_typos(slow, tmp_path).items():
        _check_typo(name, res, tmp_path)


def test_calibrate_answers_a_missing_input_and_help_before_torch(tmp_path):
    """src.calibrate, like src.correct, refuses a missing input (one error line, exit 2, no
    out_dir) and prints --help without importing torch, Lightning or OpenCV."""
    args = {
        "missing": ["src.calibrate", f"input={tmp_path / 'none'}", f"out_dir={tmp_path / 'o'}",
                    f"hydra.run.dir={tmp_path / 'h'}"],
        "help": ["src.calibrate", "--help"],
    }  # fmt: skip
    procs = {
        k: subprocess.Popen([sys.executable, "-X", "importtime", "-m", *a], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        for k, a in args.items()
    }  # fmt: skip
    res = {k: (*p.communicate(timeout=120), p.returncode) for k, p in procs.items()}
    _, err, code = res["missing"]
    assert code == USER_ERROR_EXIT and not (tmp_path / "o").exists()
    assert [ln for ln in err.splitlines() if not ln.startswith("import time:")] == [
        f"error: input={tmp_path / 'none'}: not found"
    ]
    assert res["help"][2] == 0 and "calibrate" in res["help"][0]
    for name, (_, err, _) in res.items():
        imported = {ln.split("|")[-1].strip() for ln in err.splitlines() if "|" in ln}
        assert "omegaconf" in imported and not imported & {"torch", "lightning", "cv2"}, name


def test_correct_reports_a_bad_recording_before_torch(tmp_path):
    """A recording the reader refuses (here a description file with a unit it does not know) is
    one error line before torch or Lightning is imported: src.correct opens it first."""
    from src.benchmarks.correct import bad_description

    rec = bad_description(tmp_path / "phone")
    proc = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "src.correct", f"input={rec}",
         f"out_dir={tmp_path / 'o'}", f"hydra.run.dir={tmp_path / 'h'}"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == USER_ERROR_EXIT and not (tmp_path / "o").exists()
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "recording.yaml: gyro.unit: unit 'rpm'" in errors[0]
    imported = {ln.split("|")[-1].strip() for ln in proc.stderr.splitlines() if "|" in ln}
    assert "cv2" in imported and not imported & {"torch", "lightning"}


@pytest.mark.parametrize(
    ("app", "override", "new"),
    [
        ("eval", "row_dt=1e-4", "row_delay_s"),  # old name
        ("calibrate", "estimate_line_delay=false", "estimate_row_delay"),  # old name
        ("calibrate", "line_delay_steps=21", "row_delay_steps"),  # old name
        ("calibrate", "max_line_delay_rel_sigma=0.2", "max_row_delay_rel_sigma"),  # old name
    ],
)
def test_a_renamed_option_is_refused_with_its_new_name(app, override, new):
    """Issue 30's renames: the old option names one error that says the new one (which the
    config has), never a silent no-op."""
    import importlib

    from src.utils.cli import check_overrides
    from src.utils.errors import UserError

    importlib.import_module(f"src.{app}")  # the configs its module stores (input_options)
    old = override.split("=")[0]
    with pytest.raises(UserError, match=rf"^unknown option '{old}': it was renamed '{new}'"):
        check_overrides(app, [override])
    assert check_overrides(app, [f"{new}={override.split('=')[1]}"]) == []
