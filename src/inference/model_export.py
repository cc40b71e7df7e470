"""The task behind ``python -m src.export``: checkpoint -> ONNX / TorchScript file, checked.

The checkpoint is rebuilt on its own (``src.evaluation.checkpoints``); its kind (pose or depth)
is read from it. The export needs the network's input camera (its image size); a checkpoint that
records none is refused. After writing, the file is run by onnxruntime / ``torch.jit`` on an
example input and compared with the PyTorch network (``max_abs_diff``, poses in m / rad).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig

from src.evaluation.checkpoints import (
    DEPTH_TARGET,
    POSE_TARGET,
    CheckpointError,
    load_checkpoint_model,
    safe_load_checkpoint,
)
from src.inference.backends import load_network
from src.models.export import export_inputs, export_onnx, export_torchscript
from src.models.spec import SPEC_KEY
from src.utils.errors import UserError

log = logging.getLogger(__name__)

__all__ = ["ExportError", "export_checkpoint", "parity", "run_export"]

FORMATS = {"onnx": ".onnx", "torchscript": ".pt"}


class ExportError(UserError):
    """The export cannot run as configured; the message names the setting."""


def _kind_of(ckpt: Path) -> str:
    data = safe_load_checkpoint(ckpt)
    spec = (data.get("hyper_parameters") or {}).get(SPEC_KEY)
    target = (spec or {}).get("module")
    if target is None:
        from omegaconf import OmegaConf

        from src.evaluation.checkpoints import run_dir_of

        cfg = OmegaConf.load(run_dir_of(ckpt.resolve()) / ".hydra" / "config.yaml")
        target = OmegaConf.select(cfg, "model._target_", default=None)
    kinds = {POSE_TARGET: "pose", DEPTH_TARGET: "depth"}
    if target not in kinds:
        raise CheckpointError(f"ckpt={ckpt}: a {target} checkpoint, not a pose or depth network")
    return kinds[target]


def export_checkpoint(
    ckpt: str | Path, fmt: str, out: str | Path, opset: int | None = None, dynamo: bool = False
) -> dict[str, Any]:
    """Export ``ckpt`` as ``fmt`` (``onnx`` / ``torchscript``) to ``out``; returns the metadata."""
    ckpt = Path(ckpt).expanduser()
    if fmt not in FORMATS:
        raise ExportError(f"format must be one of {list(FORMATS)}, got {fmt!r}")
    if not ckpt.is_file():
        raise CheckpointError(f"ckpt={ckpt}: checkpoint file does not exist")
    kind = _kind_of(ckpt)
    loaded = load_checkpoint_model(ckpt, kind, "ckpt")
    if loaded.camera is None:
        raise ExportError(
            f"ckpt={ckpt}: the checkpoint records no input camera (image size); re-save it from "
            "a run whose training data is on disk"
        )
    meta = {
        "kind": kind,
        "net": loaded.net_args,
        "sensors": loaded.sensors,
        "input": loaded.camera,
        "label": loaded.label,
        "checkpoint": str(ckpt),
    }
    out = Path(out).expanduser()
    out.parent.mkdir(parents=True, exist_ok=True)
    net = loaded.net.cpu().eval()
    if fmt == "onnx":
        written = export_onnx(net, meta, out, opset=opset, dynamo=dynamo)
    else:
        written = export_torchscript(net, meta, out)
    return written


def parity(ckpt: str | Path, exported: str | Path, kind: str, batch: int = 2) -> float:
    """Largest absolute difference between the exported file and the PyTorch network on one
    example input (poses in m / rad, depth in m)."""
    ref = load_network(ckpt, kind, "ckpt", backend="torch")
    other = load_network(exported, kind, "out")
    inputs = export_inputs({"kind": kind, "input": ref.camera, "sensors": ref.sensors,
                            "net": ref.net_args}, batch=batch)  # fmt: skip
    imu = inputs.get("imu")
    full = None
    if imu is not None:  # the runners select their channels from the full (B, H, 6) IMU
        from src.formats.processed import SENSOR_CHANNELS

        full = torch.zeros(*imu.shape[:2], 6)
        full[..., list(SENSOR_CHANNELS[ref.sensors])] = imu
    args = (inputs["image"], full, inputs.get("row_dt"))
    return float((ref(*args) - other(*args)).abs().max())


def run_export(cfg: DictConfig) -> dict[str, Any]:
    """Run the export ``cfg`` (``conf/export.yaml``) describes."""
    if not cfg.get("ckpt"):
        raise ExportError("give ckpt=<checkpoint>")
    fmt = str(cfg.get("format", "onnx"))
    if fmt not in FORMATS:
        raise ExportError(f"format must be one of {list(FORMATS)}, got {fmt!r}")
    ckpt = Path(cfg.ckpt).expanduser()
    out = Path(cfg.out).expanduser() if cfg.get("out") else ckpt.with_suffix(FORMATS[fmt])
    written = export_checkpoint(ckpt, fmt, out, cfg.get("opset"), bool(cfg.get("dynamo", False)))
    diff = parity(ckpt, out, written["kind"], int(cfg.get("check_batch", 2)))
    opset = f", opset {written['opset']}" if "opset" in written else ""
    log.info(
        f"{out}: {written['label']} ({written['kind']}) as {fmt}{opset}, input "
        f"{written['input']['width']}x{written['input']['height']}; largest difference to "
        f"PyTorch {diff:.3g}"
    )
    return {**written, "out": str(out), "max_abs_diff": diff}
