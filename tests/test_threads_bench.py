"""``python -m src.bench target=threads`` on a tiny recording: every run, thread count and
condition measured, the default's standing computed from the same numbers, the load stopped."""

from __future__ import annotations

import os

import pytest

from src.bench import run_benchmark
from src.benchmarks import threads as bench
from src.inference.run import default_threads, usable_cores
from tests.conftest import compose_config


def test_threads_benchmark_measures_the_defaults(tmp_path):
    cfg = compose_config(
        "bench",
        [
            "target=threads",
            f"target.raw_dir={tmp_path / 'raw'}",
            "target.sim.frames=2",
            "target.sim.raw_resolution=[160,128]",
            "target.size=[64,64]",
            "target.backbone=resnet18",
            "target.threads=[1,2]",
            "target.runs=[torch,gyro]",
            "target.load_procs=1",
            "target.settle_s=0",
            "target.warmup_frames=1",
            f"target.results_dir={tmp_path / 'results'}",
        ],
        output_dir=tmp_path / "bench",
    )
    res = run_benchmark(cfg)["results"]
    cores = usable_cores()
    assert res["cores"] == cores and res["load_procs"] == 1 and res["frames"] == 2
    ok = True
    for condition in ("idle", "load"):
        r = res[condition]
        assert r["loadavg_before"] is not None and r["loadavg_after"] is not None
        for name, method in (("torch", "network"), ("gyro", "gyro")):
            m = r[name]
            default = default_threads(method, None if name == "gyro" else name, cores)
            assert m["default"] == default
            assert {"threads_1", "threads_2", f"threads_{default}"} <= set(m)
            assert all(m[f"threads_{n}"] > 0 for n in (1, 2))
            assert m["best"] == max((1, 2), key=lambda n: m[f"threads_{n}"])
            ratio = m[f"threads_{default}"] / m[f"threads_{m['best']}"]
            assert m["default_x_best"] == pytest.approx(ratio)
            ok &= ratio >= 0.9
    assert res["default_ok"] == ok
    md = (tmp_path / "results" / "threads.md").read_text()
    assert "python -m src.bench" in md and "| 1 thread | 2 threads |" in md
    g = res["load"]["gyro"]
    row = f"| load | gyro | {g['threads_1']:.2f} | {g['threads_2']:.2f} | {g['best']} |"
    assert row in md and (tmp_path / "results" / "threads.json").is_file()
    assert ("default is within" in md) == ok


def test_busy_processes_are_stopped():
    procs = bench.busy_processes(2)
    assert all(p.poll() is None for p in procs)
    bench.stop(procs)
    for p in procs:
        assert p.returncode is not None
        with pytest.raises(ProcessLookupError):
            os.kill(p.pid, 0)


def test_busy_processes_end_with_their_parent(tmp_path):
    """Killed, the bench leaves no busy loop behind."""
    import subprocess
    import sys
    import time

    from tests.conftest import ROOT

    code = (
        "from src.benchmarks.threads import busy_processes; import time; "
        "print(' '.join(str(p.pid) for p in busy_processes(2)), flush=True); time.sleep(60)"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE,
                              text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})  # fmt: skip
    pids = [int(x) for x in parent.stdout.readline().split()]
    parent.kill()
    parent.wait()
    deadline = time.time() + 20
    while time.time() < deadline:
        alive = []
        for pid in pids:
            try:
                os.kill(pid, 0)
                alive.append(pid)
            except ProcessLookupError:
                pass
        if not alive:
            break
        time.sleep(0.1)
    assert not alive
