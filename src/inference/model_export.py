"""The task behind ``python -m src.export``: checkpoint -> ONNX / TorchScript file, checked.

The checkpoint is read once (``src.models.checkpoints.read_checkpoint``, weights only) and
rebuilt on its own; its kind (pose or depth) is read from it, and the parity check runs that same
model. The export needs the network's input camera (its image size); a checkpoint that
records none is refused. After writing, the file is run by onnxruntime / ``torch.jit`` on an
example input and compared with the PyTorch network (``max_abs_diff``, poses in m / rad).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig

from src.inference.backends import load_network, torch_network
from src.inference.options import export_options
from src.models.checkpoints import CheckpointError, LoadedModel, load_checkpoint_model
from src.models.export import export_inputs, export_onnx, export_torchscript
from src.models.shipped import is_shipped
from src.utils.errors import UserError

log = logging.getLogger(__name__)

__all__ = ["ExportError", "export_checkpoint", "parity", "run_export"]

FORMATS = {"onnx": ".onnx", "torchscript": ".pt"}


class ExportError(UserError):
    """The export cannot run as configured; the message names the setting."""


def _load(ckpt: Path | str) -> LoadedModel:
    """The checkpoint rebuilt once (read by ``src.models.checkpoints.read_checkpoint``,
    weights only; its kind is the checkpoint's own; ``shipped:<name>`` a shipped network)."""
    if not is_shipped(ckpt) and not Path(ckpt).is_file():
        raise CheckpointError(f"ckpt={ckpt}: checkpoint file does not exist")
    return load_checkpoint_model(ckpt, None, "ckpt")


def _export_camera(loaded: LoadedModel, ckpt: Path | str, size: Any) -> dict[str, Any]:
    """The exported file's input camera: the checkpoint's training camera, or for a network of
    any camera (no training camera) the ``size=[W, H]`` it is exported at (an exported graph has
    a fixed image size; ``src.correct`` feeds it images of that size)."""
    if size is not None:
        w, h = (int(x) for x in size)
        if loaded.camera is not None and (w, h) != (
            int(loaded.camera["width"]),
            int(loaded.camera["height"]),
        ):
            raise ExportError(
                f"size=[{w},{h}]: ckpt={ckpt} was trained on "
                f"{loaded.camera['width']}x{loaded.camera['height']} images; leave size unset"
            )
        if loaded.camera is None:
            return {"width": w, "height": h, "intrinsics": None, "row_delay_s": None}
    if loaded.camera is None:
        raise ExportError(
            f"ckpt={ckpt}: the checkpoint records no input camera (a network for any camera, or "
            "one re-saved without its training data): give the image size to export it at, "
            "size=[W,H] (the size src.correct will feed it)"
        )
    return loaded.camera


def export_checkpoint(
    ckpt: str | Path,
    fmt: str,
    out: str | Path,
    opset: int | None = None,
    dynamo: bool = False,
    loaded: LoadedModel | None = None,
    size: Any = None,
) -> dict[str, Any]:
    """Export ``ckpt`` as ``fmt`` (``onnx`` / ``torchscript``) to ``out``; returns the metadata.
    ``loaded``: the checkpoint already rebuilt (:func:`load_checkpoint_model`; not read again);
    ``size``: ``[W, H]`` for a network without a training camera (:func:`_export_camera`)."""
    ckpt = ckpt if is_shipped(ckpt) else Path(ckpt).expanduser()
    if fmt not in FORMATS:
        raise ExportError(f"format must be one of {list(FORMATS)}, got {fmt!r}")
    loaded = loaded or _load(ckpt)
    kind = loaded.kind
    meta = {
        "kind": kind,
        "net": loaded.net_args,
        "sensors": loaded.sensors,
        "input": _export_camera(loaded, ckpt, size),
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


def parity(
    ckpt: str | Path | LoadedModel,
    exported: str | Path,
    kind: str,
    batch: int = 2,
    camera: dict[str, Any] | None = None,
) -> float:
    """Largest absolute difference between the exported file and the PyTorch network (the
    checkpoint, or the model already rebuilt from it) on one example input (poses in m / rad,
    depth in m) of the exported file's input ``camera`` (default the checkpoint's)."""
    if isinstance(ckpt, LoadedModel):
        ref = torch_network(ckpt)
    else:
        ref = load_network(ckpt, kind, "ckpt", backend="torch")
    other = load_network(exported, kind, "out")
    inputs = export_inputs({"kind": kind, "input": camera or ref.camera, "sensors": ref.sensors,
                            "net": ref.net_args}, batch=batch)  # fmt: skip
    imu = inputs.get("imu")
    full = None
    if imu is not None:  # the runners select their channels from the full (B, H, 6) IMU
        from src.formats.processed import SENSOR_CHANNELS

        full = torch.zeros(*imu.shape[:2], 6)
        full[..., list(SENSOR_CHANNELS[ref.sensors])] = imu
    args = (inputs["image"], full, inputs.get("row_delay_s"), inputs.get("imu_window"))
    b, _, h, w = inputs["image"].shape
    k = torch.tensor([[float(w), float(w), (w - 1) / 2, (h - 1) / 2]]).expand(b, 4)
    return float((ref(*args, intrinsics=k) - other(*args, intrinsics=k)).abs().max())


def run_export(cfg: DictConfig) -> dict[str, Any]:
    """Run the export ``cfg`` (``conf/export.yaml``; keys it lacks take their defaults from
    :class:`src.inference.options.ExportOptions`) describes."""
    opts = export_options(cfg)
    if not opts.ckpt:
        raise ExportError("give ckpt=<checkpoint>")
    fmt = str(opts.format)
    if fmt not in FORMATS:
        raise ExportError(f"format must be one of {list(FORMATS)}, got {fmt!r}")
    shipped = is_shipped(opts.ckpt)
    ckpt = str(opts.ckpt) if shipped else Path(opts.ckpt).expanduser()
    if opts.out:
        out = Path(opts.out).expanduser()
    elif shipped:
        raise ExportError(f"ckpt={ckpt}: give out=<file> for a shipped network")
    else:
        out = ckpt.with_suffix(FORMATS[fmt])
    loaded = _load(ckpt)  # the one read of the checkpoint: export and parity share it
    written = export_checkpoint(ckpt, fmt, out, opts.opset, bool(opts.dynamo), loaded=loaded,
                                size=opts.size)  # fmt: skip
    diff = parity(loaded, out, written["kind"], int(opts.check_batch), written["input"])
    opset = f", opset {written['opset']}" if "opset" in written else ""
    log.info(
        f"{out}: {written['label']} ({written['kind']}) as {fmt}{opset}, input "
        f"{written['input']['width']}x{written['input']['height']}; largest difference to "
        f"PyTorch {diff:.3g}"
    )
    return {**written, "out": str(out), "max_abs_diff": diff}
