"""Export of the networks to ONNX and TorchScript, with what a runtime needs to use them.

An exported file holds one network (RsPoseNet, VelocityNet, ImuWindowPoseNet, RsDepthNet or
FastDepthNet) with a dynamic batch dimension and fixed image size, plus a JSON metadata record
(:data:`META_KEY`): the network's kind, constructor arguments, IMU sensors and input camera (the
model spec of its checkpoint, ``src.models.spec``). ONNX keeps it in the model's
``metadata_props``, TorchScript in an extra file of the archive, so ``src.correct
backend=onnx|torchscript`` needs nothing but the file.

Inputs and outputs (float32):

- pose networks: ``image (B, 1, H, W)`` in [0, 1], ``imu (B, H, C)`` (C = the sensors' channels,
  absent for ``sensors="none"`` and VelocityNet) and, for a gyro-prior RsPoseNet or an
  ImuWindowPoseNet, ``row_delay_s (B,)`` seconds between rows, and for an ImuWindowPoseNet
  ``imu_window (B, K, 7)`` (the IMU around the frame, :mod:`src.data.imu_window`; K from the
  network's ``past_s`` / ``future_s`` / ``rate_hz``, :func:`imu_window_of`) -> ``poses (B, H,
  6)``, the network's raw output (row poses scaled by ``POSE_SCALE``);
- RsDepthNet: ``image (B, 1, H, W)`` -> ``depth (B, H, W)``.

ONNX opset: the newest the installed ``onnx`` package defines that the chosen exporter writes
(``opset=None``), or the one asked for.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from torch import nn

from src.formats.processed import SENSOR_CHANNELS

__all__ = [
    "EXPORT_VERSION",
    "META_KEY",
    "default_opset",
    "export_inputs",
    "export_onnx",
    "export_torchscript",
    "imu_window_of",
    "optimize_onnx",
    "quantize_onnx_int8",
    "read_onnx_meta",
    "read_torchscript",
    "window_size",
]

META_KEY = "rs_correction"
EXPORT_VERSION = 1


def uses_gyro_prior(net_args: Mapping[str, Any] | None) -> bool:
    """Whether a pose network of these constructor arguments needs ``row_delay_s``."""
    return bool((net_args or {}).get("gyro_prior", False))


def imu_window_of(net_args: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The IMU window (``past_s``, ``future_s``, ``rate_hz``, and ``lever_arm``: its specific
    force moved to the camera centre) a pose network of these constructor arguments takes, or
    None: a network whose class names ``imu_window`` in its
    ``batch_inputs`` (``src.models.components.imu_window_posenet.ImuWindowPoseNet``), the
    window's arguments from ``net_args`` or the class's defaults."""
    import inspect

    from hydra.utils import get_class

    target = (net_args or {}).get("_target_")
    if not target:
        return None
    try:
        cls = get_class(str(target))
    except Exception:  # a class this code does not have: no window it could serve
        return None
    if "imu_window" not in getattr(cls, "batch_inputs", ()):
        return None
    params = inspect.signature(cls.__init__).parameters
    out = {}
    for key in ("past_s", "future_s", "rate_hz"):
        default = params[key].default if key in params else None
        out[key] = float((net_args or {}).get(key, default))
    # the window's specific force at the camera centre (ImuWindowPoseNet lever_arm=calibration)
    out["lever_arm"] = (net_args or {}).get("lever_arm") == "calibration"
    return out


def window_size(window: Mapping[str, float]) -> int:
    """Samples of an IMU window (:func:`imu_window_of`), ``src.data.imu_window.window_offsets``."""
    from src.data.imu_window import window_offsets

    return len(window_offsets(window["past_s"], window["future_s"], window["rate_hz"]))


def export_inputs(meta: Mapping[str, Any], batch: int = 1) -> dict[str, torch.Tensor]:
    """Example inputs (name -> tensor) of an exported network described by ``meta``."""
    cam = meta["input"]
    h, w = int(cam["height"]), int(cam["width"])
    gen = torch.Generator().manual_seed(0)
    inputs = {"image": torch.rand(batch, 1, h, w, generator=gen)}
    if meta["kind"] == "pose":
        channels = len(SENSOR_CHANNELS[str(meta["sensors"])])
        if channels:
            inputs["imu"] = 0.1 * torch.randn(batch, h, channels, generator=gen)
        window = imu_window_of(meta.get("net"))
        if uses_gyro_prior(meta.get("net")) or window is not None:
            inputs["row_delay_s"] = torch.full((batch,), float(cam.get("row_delay_s") or 1e-4))
        if window is not None:  # gravity along y, a little motion, every sample valid
            k = window_size(window)
            win = torch.zeros(batch, k, 7)
            win[..., :6] = 0.1 * torch.randn(batch, k, 6, generator=gen)
            win[..., 4] += 9.81
            win[..., 6] = 1.0
            inputs["imu_window"] = win
    return inputs


class _Wrapped(nn.Module):
    """The network with the exported call signature (named inputs in a fixed order)."""

    def __init__(self, net: nn.Module, names: list[str]) -> None:
        super().__init__()
        self.net = net
        self.names = names

    def forward(self, *args: torch.Tensor) -> torch.Tensor:
        given = dict(zip(self.names, args, strict=True))
        if "imu_window" in given:
            return self.net(given["image"], given["imu"], given["row_delay_s"], given["imu_window"])
        if "row_delay_s" in given:
            return self.net(given["image"], given.get("imu"), row_delay_s=given["row_delay_s"])
        if "imu" in given:
            return self.net(given["image"], given["imu"])
        return self.net(given["image"])


def default_opset(dynamo: bool) -> int:
    """The newest ONNX opset that both the installed ``onnx`` and torch's exporter support."""
    import onnx
    import torch.onnx._constants as constants

    limit = constants.ONNX_MAX_OPSET if dynamo else constants.ONNX_TORCHSCRIPT_EXPORTER_MAX_OPSET
    return int(min(onnx.defs.onnx_opset_version(), limit))


def export_onnx(
    net: nn.Module,
    meta: Mapping[str, Any],
    out: str | Path,
    opset: int | None = None,
    dynamo: bool = False,
) -> dict[str, Any]:
    """Write ``net`` as ONNX (dynamic batch) with ``meta`` in its metadata; returns the meta
    written (with ``opset`` and ``format``).

    Args:
        net: the network, in eval mode on the CPU.
        meta: ``kind``, ``net``, ``sensors``, ``input`` (the camera) and anything else to record.
        out: the ``.onnx`` file (written under a temporary name, then renamed).
        opset: ONNX opset, None = :func:`default_opset`.
        dynamo: use torch's ``torch.export``-based exporter (slower to export; the default is the
            TorchScript-based one).
    """
    import onnx

    from src.utils.io import atomic_write

    out = Path(out)
    opset = default_opset(dynamo) if opset is None else int(opset)
    inputs = export_inputs(meta, batch=2)
    names = list(inputs)
    output = "poses" if meta["kind"] == "pose" else "depth"
    wrapped = _Wrapped(net.eval(), names).eval()
    tmp = out.with_name(f".{out.name}.export")
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")  # tracer and deprecation chatter of torch.onnx
        if dynamo:
            batch = torch.export.Dim("batch")  # one entry: the wrapper's *args
            torch.onnx.export(
                wrapped, tuple(inputs.values()), str(tmp), input_names=names,
                output_names=[output], opset_version=opset, dynamo=True,
                dynamic_shapes=(tuple({0: batch} for _ in names),), verbose=False,
            )  # fmt: skip
        else:
            axes = {n: {0: "batch"} for n in [*names, output]}
            torch.onnx.export(
                wrapped, tuple(inputs.values()), str(tmp), input_names=names,
                output_names=[output], opset_version=opset, dynamo=False, dynamic_axes=axes,
            )  # fmt: skip
    model = onnx.load(str(tmp), load_external_data=True)
    tmp.unlink()
    for extra in out.parent.glob(f".{out.name}.export*"):
        extra.unlink()
    written = {**dict(meta), "format": "onnx", "opset": opset, "version": EXPORT_VERSION}
    written["inputs"] = names
    entry = model.metadata_props.add()
    entry.key, entry.value = META_KEY, json.dumps(written, sort_keys=True)
    atomic_write(out, model.SerializeToString())
    return written


def export_torchscript(net: nn.Module, meta: Mapping[str, Any], out: str | Path) -> dict[str, Any]:
    """Write ``net`` as a traced TorchScript archive with ``meta`` as the extra file
    ``<META_KEY>.json``; returns the meta written. (torch marks TorchScript deprecated in favour
    of ``torch.export``; it still loads with plain ``torch.jit.load`` and no project code.)"""
    import io

    from src.utils.io import atomic_write

    out = Path(out)
    inputs = export_inputs(meta, batch=2)
    wrapped = _Wrapped(net.eval(), list(inputs)).eval()
    written = {**dict(meta), "format": "torchscript", "version": EXPORT_VERSION}
    written["inputs"] = list(inputs)
    buf = io.BytesIO()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        traced = torch.jit.trace(wrapped, tuple(inputs.values()), check_trace=False)
        torch.jit.save(traced, buf, _extra_files={f"{META_KEY}.json": json.dumps(written)})
    atomic_write(out, buf.getvalue())
    return written


def _write_with_meta(model: Any, meta: Mapping[str, Any], out: Path) -> None:
    """Write an ONNX ``model`` with ``meta`` as its only :data:`META_KEY` record, atomically."""
    from src.utils.io import atomic_write

    for entry in list(model.metadata_props):
        if entry.key == META_KEY:
            model.metadata_props.remove(entry)
    entry = model.metadata_props.add()
    entry.key, entry.value = META_KEY, json.dumps(dict(meta), sort_keys=True)
    atomic_write(out, model.SerializeToString())


def optimize_onnx(path: str | Path, out: str | Path) -> dict[str, Any]:
    """onnxruntime's offline graph optimisation of an exported file (constant folding, node
    fusions: ``ORT_ENABLE_EXTENDED``, which stays portable across CPUs), written to ``out`` with
    the metadata record kept (``optimized: "extended"`` added); returns that record."""
    import onnx
    import onnxruntime as ort

    path, out = Path(path), Path(out)
    meta = read_onnx_meta(path)
    if meta is None:
        raise ValueError(f"{path}: no {META_KEY} metadata (not written by export_onnx)")
    tmp = out.with_name(f".{out.name}.opt")
    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_EXTENDED
    opts.optimized_model_filepath = str(tmp)
    ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
    model = onnx.load(str(tmp))
    tmp.unlink()
    meta = {**meta, "optimized": "extended"}
    _write_with_meta(model, meta, out)
    return meta


def quantize_onnx_int8(
    path: str | Path, out: str | Path, feeds: list[dict[str, Any]]
) -> dict[str, Any]:
    """Static int8 quantisation of the convolutions (onnxruntime, QDQ format, per-channel int8
    weights, uint8 activations calibrated by min-max on ``feeds``; everything else, e.g. the
    gyro integration and the small MLP heads, stays float) of an exported file, metadata kept
    (``quantized: "int8"`` added); returns that record.

    Args:
        path: an ONNX file of :func:`export_onnx` (or :func:`optimize_onnx`).
        out: the quantised file.
        feeds: calibration inputs, each ``{input name: float32 array}`` as the file takes them
            (real images: the activation ranges come from them).
    """
    import onnx
    from onnxruntime.quantization import (
        CalibrationDataReader,
        QuantFormat,
        QuantType,
        quant_pre_process,
        quantize_static,
    )

    path, out = Path(path), Path(out)
    meta = read_onnx_meta(path)
    if meta is None:
        raise ValueError(f"{path}: no {META_KEY} metadata (not written by export_onnx)")
    if not feeds:
        raise ValueError("quantize_onnx_int8: needs calibration inputs")

    class _Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self.items = iter(feeds)

        def get_next(self) -> dict[str, Any] | None:
            return next(self.items, None)

    pre = out.with_name(f".{out.name}.pre")
    tmp = out.with_name(f".{out.name}.q")
    try:
        quant_pre_process(str(path), str(pre), skip_symbolic_shape=True)
        quantize_static(
            str(pre), str(tmp), _Reader(), quant_format=QuantFormat.QDQ, per_channel=True,
            activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
            op_types_to_quantize=["Conv"],
        )  # fmt: skip
        model = onnx.load(str(tmp))
    finally:
        for f in (pre, tmp):
            f.unlink(missing_ok=True)
    meta = {**meta, "quantized": "int8"}
    _write_with_meta(model, meta, out)
    return meta


def read_onnx_meta(path: str | Path) -> dict[str, Any] | None:
    """The metadata record of an exported ONNX file, or None when it has none."""
    import onnx

    model = onnx.load(str(path), load_external_data=False)
    for entry in model.metadata_props:
        if entry.key == META_KEY:
            return json.loads(entry.value)
    return None


def read_torchscript(
    path: str | Path, device: str | torch.device = "cpu"
) -> tuple[torch.jit.ScriptModule, dict[str, Any] | None]:
    """An exported TorchScript archive and its metadata record (None when it has none)."""
    extra = {f"{META_KEY}.json": ""}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        module = torch.jit.load(str(path), map_location=device, _extra_files=extra)
    raw = extra[f"{META_KEY}.json"]
    return module.eval(), (json.loads(raw) if raw else None)
