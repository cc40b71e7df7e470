"""What the LightningModules show at validation / test end: the per-sequence table and examples.

The table (input EPE, EPE, Ratio per test sequence and over all frames) is printed, written as
``test_per_sequence.md`` in the run folder and, with a W&B logger, sent as a ``wandb.Table``.
Example images (RS input, GS1 ground truth, RS corrected with the predicted flow) go to loggers
that take images (W&B); others (CSV) get the scalars only.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import lightning as L
import torch
from lightning.pytorch.loggers import WandbLogger
from rich.console import Console

from src.correction.inverse_warp import correct_image
from src.utils.io import save_text_atomic
from src.utils.tables import fmt, fmt_pct, markdown_table, rich_table

log = logging.getLogger(__name__)

__all__ = ["RATIO_NOTE", "format_sequence_table", "log_example_images", "report_sequence_table"]

RATIO_NOTE = (
    "EPE: mean end-point error of the RS -> GS1 flow (px); input EPE: that of the uncorrected "
    "image; Ratio: share of frames whose EPE is below their input EPE."
)


def format_sequence_table(res: dict) -> list[list[str]]:
    """Rows ``[sequence, frames, input EPE, EPE, Ratio]`` of ``RsCorrectionMetrics.compute()``,
    one per sequence then ``all`` (cells formatted by :mod:`src.utils.tables`)."""
    rows = []
    for name, r in [*((f"{g:02d}", r) for g, r in res["groups"].items()), ("all", res)]:
        rows.append(
            [name, str(r["images"]), fmt(r["epe_input"]), fmt(r["epe"]), fmt_pct(r["ratio"])]
        )
    return rows


def report_sequence_table(
    module: L.LightningModule, res: dict, title: str = "test: RS correction per sequence"
) -> None:
    """Print the per-sequence table (rank zero), write it beside the run, send it to W&B."""
    if not module.trainer.is_global_zero:
        return
    header = ["sequence", "frames", "input EPE (px)", "EPE (px)", "Ratio"]
    rows = format_sequence_table(res)
    Console().print(rich_table(header, rows, title=title))
    Console().print(RATIO_NOTE)
    out = Path(module.trainer.default_root_dir) / "test_per_sequence.md"
    try:
        save_text_atomic(out, markdown_table(header, rows) + f"\n{RATIO_NOTE}\n")
    except OSError as err:
        log.warning(f"could not write {out}: {err}")
    for lg in module.loggers:
        if isinstance(lg, WandbLogger):
            lg.log_table(key="test/per_sequence", columns=header, data=rows)


def log_example_images(
    module: L.LightningModule, stage: str, examples: dict[str, Any] | None
) -> None:
    """Send RS / GS1 / corrected examples to every W&B logger (no-op for other loggers)."""
    loggers = [lg for lg in module.loggers if isinstance(lg, WandbLogger)]
    if not loggers or not examples or not module.trainer.is_global_zero:
        return
    rs = examples["image"][:, 0].float()
    corrected = correct_image(rs, examples["flow"].float())
    panels = {"rs": rs, "corrected": corrected}
    if "image_gs" in examples:
        panels["gs1"] = examples["image_gs"][:, 0].float()
    captions = [
        f"seq {int(s):02d} frame {int(f)}"
        for s, f in zip(examples["seq_id"], examples["frame"], strict=True)
    ]
    for lg in loggers:
        for name, imgs in panels.items():
            lg.log_image(
                key=f"{stage}/{name}",
                images=[(img.clamp(0, 1) * 255).to(torch.uint8).numpy() for img in imgs],
                caption=captions,
                step=module.global_step,
            )
