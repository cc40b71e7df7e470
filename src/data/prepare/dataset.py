"""``prepare_dataset``: raw TUM-RS sequences -> the processed training set, every step of
``src.data.prepare`` run over every sequence (threads, progress, resume, summary table)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import fields
from pathlib import Path
from typing import Any

import cv2
import torch
from rich.console import Console

from src.data.prepare.flow import build_flow
from src.data.prepare.pipeline import (
    PrepareOptions,
    SeqSummary,
    prepare_sequence,
    progress_bars,
    summary_table,
)
from src.data.tumrs import find_sequences, read_rs_timing, read_sequence
from src.formats.processed import check_size
from src.utils.errors import UserError

__all__ = ["RESOLUTION", "PrepareOptions", "SeqSummary", "prepare_dataset"]

RESOLUTION: tuple[int, int] = (320, 256)
"""The processed size (W, H) when none is given: the paper's (conf/prepare.yaml's
``resolution``, composed from here by src/prepare.py)."""


@contextmanager
def _threads(torch_threads: int | None, cv2_threads: int | None) -> Iterator[None]:
    """Set torch / OpenCV thread counts for the run and restore them afterwards."""
    old = torch.get_num_threads(), cv2.getNumThreads()
    if torch_threads:
        torch.set_num_threads(int(torch_threads))
    if cv2_threads:
        cv2.setNumThreads(int(cv2_threads))
    try:
        yield
    finally:
        torch.set_num_threads(old[0])
        cv2.setNumThreads(old[1])


def prepare_dataset(
    raw_dir: str | Path,
    out_dir: str | Path,
    resolution: tuple[int, int] = RESOLUTION,
    seqs: Iterable[int] | None = None,
    flow: Mapping[str, Any] | None = None,
    progress: bool = True,
    **opts: Any,
) -> dict[int, SeqSummary]:
    """Process raw TUM-RS sequences into the processed layout (resumable).

    Args:
        raw_dir: folder holding ``dataset-seq<N>`` folders.
        out_dir: root of the processed set (``seq<NN>/cam1/...`` is written below it).
        resolution: output (W, H), multiples of 32 (:data:`src.formats.processed.SIZE_MULTIPLE`;
            default :data:`RESOLUTION`).
        seqs: sequence numbers to process (default: every ``dataset-seq*`` found).
        flow: flow settings ``{method: dis|raft, ...}`` (conf/flow/*.yaml); default DIS.
        progress: show progress bars and print the closing summary.
        **opts: :class:`PrepareOptions` fields (consistency_px, min_parallax_deg, ...).

    Returns:
        Sequence number -> :class:`SeqSummary` (frames read, kept, dropped and why).

    Raises:
        ValueError: an unknown option, a bad resolution or a sequence not found in ``raw_dir``.
    """
    # every setting is checked before any work: the networks take multiples of 32 only
    size = check_size(resolution, "resolution")
    known = {f.name for f in fields(PrepareOptions)}
    unknown = sorted(set(opts) - known)
    if unknown:
        raise UserError(f"prepare_dataset: unknown option(s) {unknown}; known: {sorted(known)}")
    options = PrepareOptions(**opts)
    found = find_sequences(raw_dir)
    wanted = sorted(found) if seqs is None else sorted(int(s) for s in seqs)
    missing = [s for s in wanted if s not in found]
    if missing:
        raise UserError(
            f"prepare_dataset: sequence(s) {missing} not found in {raw_dir} "
            f"(found: {sorted(found)})"
        )
    if not wanted:
        raise UserError(f"prepare_dataset: no dataset-seq* folder in {raw_dir}")
    row_delay, shift = options.row_delay_s, None
    if options.timing_camchain is not None:  # one rig calibration for every sequence
        shift, stated = read_rs_timing(options.timing_camchain)
        row_delay = row_delay if row_delay is not None else stated
    flow_cfg = dict(flow) if flow is not None else {"method": "dis"}
    estimator = build_flow(flow_cfg)
    summaries: dict[int, SeqSummary] = {}
    with _threads(options.torch_threads, options.cv2_threads), progress_bars(progress) as bars:
        seq_task = bars.add_task("sequences", total=len(wanted))
        for seq in wanted:
            raw = read_sequence(found[seq], row_delay_s=row_delay, timeshift_cam_imu_s=shift)
            summaries[seq] = prepare_sequence(raw, out_dir, size, estimator, options, bars)
            bars.advance(seq_task)
    if progress:
        Console().print(summary_table(summaries.values()))
    return summaries
