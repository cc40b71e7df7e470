"""The notebooks run top to bottom on small simulated data (nbclient), so they never rot."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import cv2
import nbformat
import numpy as np
import pytest
import yaml
from nbclient import NotebookClient

from src.data.prepare import prepare_dataset
from src.data.processed import find_processed_sequences, open_processed_sequence
from src.sim import record_dataset
from tests.conftest import ROOT
from tests.tiny_runs import job_dirs

NOTEBOOKS = ROOT / "notebooks"


def run_notebook(name: str, env: dict[str, str], monkeypatch) -> nbformat.NotebookNode:
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOKS)}}
    ).execute()
    return nb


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


def test_dataset_tour(tour_data, monkeypatch):
    nb = run_notebook("01_dataset_tour.ipynb", {"RSC_NOTEBOOK_DATA": str(tour_data)}, monkeypatch)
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
    ckpt = job_dirs(tiny_multirun)[0] / "checkpoints" / "best.ckpt"  # weights only
    assert ckpt.is_file()
    eval_dir = tmp_path / "eval"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "src.eval",
            f"pose_ckpt={ckpt}",
            "depth=gt",
            "references=[]",
            "odometry.enabled=false",
            "data=tumrs",
            f"data.root={_data_root(job_dirs(tiny_multirun)[0])}",
            "data.test_seqs=[2]",
            "data.num_workers=0",
            "extras.print_config=false",
            f"hydra.run.dir={eval_dir}",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    nb = run_notebook(
        "02_results.ipynb",
        {"RSC_SWEEP_DIR": str(tiny_multirun), "RSC_EVAL_DIR": str(eval_dir)},
        monkeypatch,
    )
    text, figures = outputs(nb)
    assert figures == 2  # the ablation bar chart, RS / corrected / GS1
    epe_none = json.loads((job_dirs(tiny_multirun)[0] / "metrics.json").read_text())["test/epe"]
    assert f"None  0: test/epe = {epe_none}" in text
    err = re.search(r"mean \|image - GS1\|: RS ([\d.]+), corrected ([\d.]+)", text)
    assert err is not None
    # the printed errors are those of one of the evaluation's corrected frames, recomputed here
    seq = open_processed_sequence(
        find_processed_sequences(_data_root(job_dirs(tiny_multirun)[0]))[2]
    )
    pairs = set()
    for png in sorted((eval_dir / "corrected" / "seq02").glob("*/*.png")):
        i = int(png.stem)
        gs1 = seq.image_gs(i).astype(float)
        corrected = cv2.imread(str(png), cv2.IMREAD_UNCHANGED).astype(float)
        rs = np.abs(seq.image(i) - gs1).mean()
        pairs.add((f"{rs:.2f}", f"{np.abs(corrected - gs1).mean():.2f}"))
    assert (err.group(1), err.group(2)) in pairs, (err.groups(), sorted(pairs))
    assert float(err.group(1)) > 0.5  # the RS frame differs visibly from its GS1 image
