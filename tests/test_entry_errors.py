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
            ["src.simulate", f"out_dir={tmp / 'sim'}", "raw_resolution=[100,100]",
             f"hydra.run.dir={tmp / 'simulate'}", *run],
            r"raw_resolution \[100, 100\] does not match the rig's aspect",
        ),
        "report": (
            ["src.report", str(tmp / "no_multirun")],
            r"no_multirun: multirun folder does not exist",
        ),
        "bench": (
            ["src.bench", "target=sim", "target.resolutions=[[100,100]]",
             f"hydra.run.dir={tmp / 'bench'}"],
            r"raw_resolution \[100, 100\] does not match the rig's aspect",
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
