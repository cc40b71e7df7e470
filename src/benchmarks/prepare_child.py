"""One ``prepare_dataset`` run in a fresh process, for ``target=prepare``'s whole-pipeline
timing and peak memory (``src.benchmarks.prepare``): ``python -m src.benchmarks.prepare_child
<raw_dir> <out_dir> <torch_threads> <cv2_threads>`` processes the recording at the default size
(``src.data.prepare.RESOLUTION``) and prints its timings and memory as one JSON line.

The tracemalloc peak counts the pipeline's imports too: tracing starts before
``src.data.prepare`` is imported (this module imports only the standard library at the top).
"""

from __future__ import annotations

import json
import resource
import sys
import time
import tracemalloc
from typing import Any

__all__ = ["main", "prepare_once"]


def prepare_once(
    raw_dir: str, out_dir: str, torch_threads: int, cv2_threads: int
) -> dict[str, Any]:
    """Process ``raw_dir`` (one sequence) into ``out_dir``; returns the frames written, the wall
    time, frames/s (the setup step left out), CPU ms per frame (startup included), ms per frame
    of each step, the process's peak RSS and the tracemalloc peak (MB)."""
    tracemalloc.start()
    from src.data.prepare import prepare_dataset

    t0, c0 = time.perf_counter(), time.process_time()
    summaries = prepare_dataset(
        raw_dir, out_dir, progress=False, torch_threads=torch_threads, cv2_threads=cv2_threads
    )
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    _, peak = tracemalloc.get_traced_memory()
    s = next(iter(summaries.values()))
    n = s.frames_written
    frame_s = s.seconds - s.step_seconds.get("setup", 0.0)
    return {
        "frames": n,
        "wall_s": wall,
        "frames_per_s": n / frame_s,
        "cpu_ms_per_frame_incl_startup": 1e3 * cpu / n,
        "step_ms_per_frame": {k: 1e3 * v / n for k, v in s.step_seconds.items() if k != "setup"},
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "tracemalloc_peak_mb": peak / 2**20,
    }


def main(argv: list[str] | None = None) -> None:
    """``<raw_dir> <out_dir> <torch_threads> <cv2_threads>`` -> one JSON line on stdout."""
    raw, out, torch_threads, cv2_threads = sys.argv[1:] if argv is None else argv
    print(json.dumps(prepare_once(raw, out, int(torch_threads), int(cv2_threads))))


if __name__ == "__main__":
    main()
