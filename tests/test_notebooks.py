"""The notebooks run top to bottom on small simulated data, with the command
docs/guide/sweeps.md gives (``jupyter execute``), so they never rot."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import nbformat
import numpy as np
import pytest
import yaml

from src.data.prepare import prepare_dataset
from src.data.processed import find_processed_sequences, open_processed_sequence
from src.sim import record_dataset
from tests.conftest import ROOT, run_app
from tests.tiny_runs import job_dirs

NOTEBOOKS = ROOT / "notebooks"


def run_notebook(name: str, env: dict[str, str], tmp_path: Path) -> nbformat.NotebookNode:
    """``jupyter execute`` a copy of ``notebooks/<name>`` (run in its folder, the copy's) with
    ``env`` set; returns the executed notebook. The kernel imports this checkout's ``src``."""
    work = tmp_path / "nb"
    work.mkdir(exist_ok=True)
    shutil.copy(NOTEBOOKS / name, work / name)
    out = subprocess.run(
        [sys.executable, "-m", "jupyter", "execute", "--timeout=600", "--output=executed",
         str(work / name)],
        env={**os.environ, **env, "PYTHONPATH": str(ROOT)},
        capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-4000:]
    return nbformat.read(work / "executed.ipynb", as_version=4)


def outputs(nb) -> tuple[str, int]:
    """All printed text of an executed notebook, and the number of figures it drew."""
    text, figures = [], 0
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            if out.get("output_type") == "stream":
                text.append(out["text"])
            figures += "image/png" in out.get("data", {})
    return "".join(text), figures


@pytest.fixture(scope="module")
def tour_data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("notebook_data")
    record_dataset(root / "raw", seqs=(1,), frames=6, raw_resolution=(320, 256), progress=False)
    prepare_dataset(root / "raw", root / "processed", resolution=(160, 128), progress=False)
    return root


def test_notebooks_are_stripped():
    for path in sorted(NOTEBOOKS.glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        for cell in nb.cells:
            if cell.cell_type == "code":
                assert not cell.outputs and cell.execution_count is None, f"{path.name}: outputs"


def test_dataset_tour(tour_data, tmp_path):
    nb = run_notebook("01_dataset_tour.ipynb", {"RSC_NOTEBOOK_DATA": str(tour_data)}, tmp_path)
    text, figures = outputs(nb)
    assert figures == 4
    assert "ProcessedSequence" in text and "HxW=128x160" in text
    assert "IMU 200 Hz, mocap 120 Hz" in text
    share = float(re.search(r"pixels with ground truth: ([\d.]+)%", text).group(1))
    assert 30.0 < share <= 100.0
    gap = float(re.search(r"rotation - integrated gyro\| = ([\d.e+-]+) rad", text).group(1))
    assert gap < 5e-3  # the row gyroscope integrates to the row poses' rotation


def _data_root(job: Path) -> str:
    """The processed folder a training job ran on, from its saved config."""
    return yaml.safe_load((job / ".hydra" / "config.yaml").read_text())["data"]["root"]


def test_results(tiny_multirun, tmp_path, monkeypatch):
    """02_results on a real 2-job multirun and a real evaluation of its first job."""
    first = job_dirs(tiny_multirun)[0]
    ckpt = first / "checkpoints" / "best.ckpt"  # weights only
    assert ckpt.is_file()
    eval_dir = tmp_path / "eval"
    args = [
        f"pose_ckpt={ckpt}",
        "depth=gt",
        "references=[]",
        "odometry.enabled=false",
        "data=tumrs",
        f"data.root={_data_root(first)}",
        "data.test_seqs=[2]",
        "data.num_workers=0",
        "extras.print_config=false",
        f"hydra.run.dir={eval_dir}",
    ]
    # src.eval's main() in this process (the notebook, not the command line, is tested here)
    assert run_app("eval", args, monkeypatch) == 0
    nb = run_notebook(
        "02_results.ipynb",
        {"RSC_SWEEP_DIR": str(tiny_multirun), "RSC_EVAL_DIR": str(eval_dir)},
        tmp_path,
    )
    text, figures = outputs(nb)
    assert figures == 2  # the per-row pose errors, the failure cases
    # one per-row line per job of the sweep, named by its column and folder
    for job, label in zip(job_dirs(tiny_multirun), ("None", "Full"), strict=True):
        line = re.search(rf"{label} \({re.escape(job.name)}\): last row rotation error ([\d.]+) "
                         r"deg, translation error ([\d.]+) mm", text)  # fmt: skip
        assert line is not None, text
        assert float(line.group(1)) > 0 and float(line.group(2)) > 0
    assert re.search(r"gyro integration: last row rotation error [\d.]+ deg", text)
    # the failure cases are those of the evaluation's corrected frames, recomputed here
    seq = open_processed_sequence(find_processed_sequences(_data_root(first))[2])
    errors = {}
    for png in sorted((eval_dir / "corrected" / "seq02").glob("*/*.png")):
        i = int(png.stem)
        gs1 = seq.image_gs(i).astype(float)
        corrected = cv2.imread(str(png), cv2.IMREAD_UNCHANGED).astype(float)
        errors[(png.parent.name, i)] = (np.abs(seq.image(i) - gs1).mean(),
                                        np.abs(corrected - gs1).mean())  # fmt: skip
    assert errors
    worse = sum(c > r for r, c in errors.values())
    assert f"{len(errors)} corrected frames, {worse} made worse than the RS input" in text
    (method, frame), (rs, cor) = max(errors.items(), key=lambda kv: kv[1][1] - kv[1][0])
    assert f"worst: seq02 {method} frame {frame}: RS {rs:.2f}, corrected {cor:.2f}" in text
