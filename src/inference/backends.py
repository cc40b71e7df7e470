"""The networks of ``src.correct`` behind one call, from a checkpoint or an exported file.

``load_network(path, kind)`` returns a :class:`Network` whatever the file: a Lightning checkpoint
(``backend=torch``, rebuilt by ``src.models.checkpoints``), an ONNX file (``backend=onnx``,
run by onnxruntime) or a TorchScript archive (``backend=torchscript``), both written by
``python -m src.export`` with their metadata. Calling it returns row poses in metres / radians
(the networks' ``POSE_SCALE`` divided out) or depth in metres.
"""

from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from src.formats.processed import POSE_SCALE, SENSOR_CHANNELS
from src.models.checkpoints import CheckpointError, LoadedModel, load_checkpoint_model
from src.models.components.fastnet import metric_depth
from src.models.export import imu_window_of, read_onnx_meta, read_torchscript, uses_gyro_prior
from src.models.shipped import is_shipped, shipped_path

__all__ = ["BACKENDS", "Network", "backend_of", "load_network", "torch_network"]

log = logging.getLogger(__name__)

BACKENDS = ("torch", "onnx", "torchscript")
_SUFFIX = {".ckpt": "torch", ".onnx": "onnx", ".pt": "torchscript", ".ts": "torchscript"}
# inputs of exported files renamed since (old name -> the Network input it takes): files exported
# before issue 30 named the seconds between rows row_dt (old name, docs/conventions.md "Names")
_OLD_INPUT_NAMES = {"row_dt": "row_delay_s"}  # old name, read from old .onnx / .pt files
_KIND_NAMES = {
    "pose": "a pose network (RsPoseNet, VelocityNet or ImuWindowPoseNet)",
    "depth": "a depth network (RsDepthNet or FastDepthNet)",
}


def backend_of(path: Path, backend: str) -> str:
    """The backend of ``path``: ``backend`` itself, or from the file suffix for ``"auto"``."""
    if backend == "auto":
        if path.suffix not in _SUFFIX:
            raise CheckpointError(
                f"{path}: cannot tell the backend from the suffix {path.suffix!r} "
                f"(.ckpt torch, .onnx onnx, .pt torchscript); give backend=..."
            )
        return _SUFFIX[path.suffix]
    if backend not in BACKENDS:
        raise CheckpointError(f"backend must be auto or one of {list(BACKENDS)}, got {backend!r}")
    return backend


@dataclass
class Network:
    """One network ready to run.

    Attributes:
        kind: ``"pose"`` or ``"depth"``.
        path: the file.
        backend: one of :data:`BACKENDS`.
        sensors: IMU channels a pose network takes (``"none"`` for depth / VelocityNet).
        camera: its input camera (``width``, ``height``, ``intrinsics``, ``row_delay_s``) or None.
        net_args: the network's constructor arguments (``_target_`` included).
        label: the method's name (``Full``, ``SMARSC``, ``RsDepthNet``...).
        gyro_prior: the pose network takes ``row_delay_s``.
        autocast: the torch backend's autocast dtype (``bf16`` / ``fp16``) or None.
        imu_window: the IMU window the pose network takes (``past_s``, ``future_s``,
            ``rate_hz``: an ImuWindowPoseNet, ``src.models.export.imu_window_of``), or None.
    """

    kind: str
    path: Path
    backend: str
    sensors: str
    camera: dict[str, Any] | None
    net_args: dict[str, Any]
    label: str
    gyro_prior: bool = False
    autocast: str | None = None
    imu_window: dict[str, float] | None = None
    _run: Any = field(default=None, repr=False)

    @property
    def is_velocity(self) -> bool:
        """A VelocityNet (the SMARSC baseline)."""
        return "VelocityNet" in str(self.net_args.get("_target_", ""))

    @property
    def canonical_focal_px(self) -> float | None:
        """A depth network's canonical focal length (px): its output is scaled to each image's
        focal length (``src.models.components.fastnet.metric_depth``); None: a network of its
        training camera."""
        if self.kind != "depth":
            return None
        f = self.net_args.get("canonical_focal_px")
        return None if f is None else float(f)

    @property
    def fixed_size(self) -> tuple[int, int] | None:
        """``(W, H)`` of the images the network takes (its training camera's, or the size an
        exported network of any camera was exported at: an exported graph has one size), or
        None (a torch network of any camera: any size)."""
        cam = self.camera or {}
        return (int(cam["width"]), int(cam["height"])) if cam.get("width") else None

    @property
    def any_camera(self) -> bool:
        """The network serves images of any camera: a canonical-camera depth network, or an
        IMU-window pose network (its rows' poses come from the IMU and each row's time alone)."""
        return self.canonical_focal_px is not None or self.imu_window is not None

    @property
    def window_offsets(self) -> np.ndarray | None:
        """``(K,)`` seconds of the IMU window's samples relative to the frame's first row
        (``src.data.imu_window.window_offsets``), or None (no window)."""
        if self.imu_window is None:
            return None
        from src.data.imu_window import window_offsets

        w = self.imu_window
        return window_offsets(w["past_s"], w["future_s"], w["rate_hz"])

    def __call__(
        self,
        image: torch.Tensor,
        imu: torch.Tensor | None = None,
        row_delay_s: torch.Tensor | None = None,
        imu_window: torch.Tensor | None = None,
        intrinsics: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """``image (B, 1, H, W)`` in [0, 1] (and ``imu (B, H, 6)`` rotated into the camera,
        ``row_delay_s (B,)``, ``imu_window (B, K, 7)`` for an IMU-window network; ``intrinsics
        (B, 4)`` of the image for a canonical-camera depth network) -> poses ``(B, H, 6)``
        (m, rad) or depth ``(B, H, W)`` (m), float32."""
        inputs = {"image": image.float()}
        if self.kind == "pose":
            channels = list(SENSOR_CHANNELS[self.sensors])
            if channels:
                if imu is None:
                    raise ValueError(f"{self.path}: sensors={self.sensors!r} needs the row IMU")
                inputs["imu"] = imu[..., channels].float()
            if self.gyro_prior or self.imu_window is not None:
                if row_delay_s is None:
                    raise ValueError(f"{self.path}: this network needs row_delay_s")
                inputs["row_delay_s"] = row_delay_s.float()
            if self.imu_window is not None:
                if imu_window is None:
                    raise ValueError(f"{self.path}: an IMU-window network needs imu_window")
                inputs["imu_window"] = imu_window.float()
        out = self._run(inputs).float()
        if self.kind == "pose":
            return out / POSE_SCALE
        return metric_depth(out, intrinsics, self.canonical_focal_px)


def _channels_last(net: torch.nn.Module, device: torch.device) -> torch.nn.Module:
    """On the CPU a network with 2-D convolutions (FastDepthNet, RsDepthNet, the pose networks'
    encoders) in the channels-last layout: oneDNN's convolutions run without reordering the
    activations (FastDepthNet at 256 x 205: about 1.4x faster, the same depth to 1e-6 relative,
    checked by tests/test_serving_speed.py). Its inputs may stay as they are."""
    if device.type == "cpu" and any(isinstance(m, torch.nn.Conv2d) for m in net.modules()):
        net.to(memory_format=torch.channels_last)
    return net


def _torch_runner(module: torch.nn.Module, device: torch.device, autocast: str | None):
    net = module.net if hasattr(module, "net") else module
    _channels_last(net.eval().to(device), device)
    dtype = {"bf16": torch.bfloat16, "fp16": torch.float16}.get(autocast or "")

    def run(inputs: dict[str, torch.Tensor]) -> torch.Tensor:
        args = {k: v.to(device) for k, v in inputs.items()}
        ctx = (
            torch.autocast(device.type, dtype=dtype)
            if dtype is not None
            else contextlib.nullcontext()
        )
        with torch.inference_mode(), ctx:  # the inputs the network takes (Network.__call__)
            return net(**args).float()

    return run


def _input_keys(path: Path, names: list[str]) -> dict[str, str]:
    """The :class:`Network` input fed to each of an exported file's input ``names``: the name
    itself, or for an input of an older name (:data:`_OLD_INPUT_NAMES`) the input it is now,
    with a warning naming the file."""
    old = [n for n in names if n in _OLD_INPUT_NAMES]
    if old:
        new = [_OLD_INPUT_NAMES[n] for n in old]
        log.warning(
            f"{path}: exported with the old input name(s) {old}; they are fed the inputs now "
            f"named {new}; export it again (python -m src.export) to write the new names"
        )
    return {n: _OLD_INPUT_NAMES.get(n, n) for n in names}


def _onnx_runner(path: Path, device: torch.device, threads: int | None):
    import onnxruntime as ort

    opts = ort.SessionOptions()
    if threads:
        opts.intra_op_num_threads = int(threads)
        opts.inter_op_num_threads = 1
    providers = ["CPUExecutionProvider"]
    if device.type == "cuda":
        if "CUDAExecutionProvider" not in ort.get_available_providers():
            raise CheckpointError(
                f"{path}: device=cuda but this onnxruntime has no CUDAExecutionProvider "
                "(install onnxruntime-gpu)"
            )
        providers.insert(0, "CUDAExecutionProvider")
    session = ort.InferenceSession(str(path), sess_options=opts, providers=providers)
    names = [i.name for i in session.get_inputs()]
    keys = _input_keys(path, names)

    def run(inputs: dict[str, torch.Tensor]) -> torch.Tensor:
        feed = {
            n: np.ascontiguousarray(inputs[keys[n]].cpu().numpy(), dtype=np.float32) for n in names
        }
        return torch.from_numpy(session.run(None, feed)[0]).to(device)

    return run, names


def _torchscript_runner(
    path: Path, module: torch.jit.ScriptModule, names: list[str], device: torch.device
):
    keys = _input_keys(path, names)

    def run(inputs: dict[str, torch.Tensor]) -> torch.Tensor:
        with torch.inference_mode():
            return module(*(inputs[keys[n]].to(device) for n in names)).float()

    return run


def _check_meta(path: Path, meta: dict[str, Any] | None, kind: str, arg: str) -> dict[str, Any]:
    if meta is None:
        raise CheckpointError(
            f"{arg}={path}: no rs_correction metadata in the file; export it with "
            "python -m src.export ckpt=<checkpoint> format=onnx|torchscript out=<file>"
        )
    if meta.get("kind") != kind:
        raise CheckpointError(
            f"{arg}={path} is an exported {meta.get('kind')} network; {arg} needs "
            f"{_KIND_NAMES[kind]}"
        )
    return meta


def torch_network(
    loaded: LoadedModel, device: str | torch.device = "cpu", autocast: str | None = None
) -> Network:
    """The :class:`Network` (``backend=torch``) of a checkpoint already rebuilt by
    ``src.models.checkpoints.load_checkpoint_model`` (not read again)."""
    dev = torch.device(device)
    net_args = dict(loaded.net_args or {})
    return Network(
        kind=loaded.kind,
        path=loaded.ckpt,
        backend="torch",
        sensors=loaded.sensors,
        camera=loaded.camera,
        net_args=net_args,
        label=loaded.label,
        gyro_prior=uses_gyro_prior(net_args),
        autocast=autocast,
        imu_window=imu_window_of(net_args) if loaded.kind == "pose" else None,
        _run=_torch_runner(loaded.module, dev, autocast),
    )


def load_network(
    path: str | Path,
    kind: str,
    arg: str,
    backend: str = "auto",
    device: str | torch.device = "cpu",
    autocast: str | None = None,
    threads: int | None = None,
) -> Network:
    """Load a network of ``kind`` (``"pose"`` or ``"depth"``) from ``path``.

    Args:
        path: a ``.ckpt``, ``.onnx`` or TorchScript ``.pt`` file, or a shipped network's name
            (``shipped:pose``, :mod:`src.models.shipped`).
        kind: what ``arg`` needs.
        arg: the setting it came from (``pose_ckpt``), for messages.
        backend: ``auto`` (from the suffix) or one of :data:`BACKENDS`.
        device: torch device (torch, TorchScript) / execution provider (onnx).
        autocast: ``bf16`` / ``fp16`` autocast of the torch backend, or None.
        threads: onnxruntime intra-op threads (torch uses ``torch.set_num_threads``).

    Raises:
        CheckpointError: a missing file, a file of the wrong kind or without metadata.
    """
    if is_shipped(path):
        path = shipped_path(str(path), arg, kind)
    path = Path(path).expanduser()
    if not path.is_file():
        raise CheckpointError(f"{arg}={path}: file does not exist")
    backend = backend_of(path, backend)
    dev = torch.device(device)
    if backend == "torch":
        if path.suffix in (".onnx", ".pt", ".ts"):
            raise CheckpointError(f"{arg}={path}: backend=torch needs a .ckpt checkpoint")
        return torch_network(load_checkpoint_model(path, kind, arg, device=dev), dev, autocast)
    if backend == "onnx":
        try:
            meta = read_onnx_meta(path)
        except Exception as err:  # not an ONNX protobuf
            raise CheckpointError(f"{arg}={path}: not a readable ONNX file ({err})") from err
        meta = _check_meta(path, meta, kind, arg)
        run, _ = _onnx_runner(path, dev, threads)
    else:
        try:
            module, meta = read_torchscript(path, dev)
        except RuntimeError as err:
            raise CheckpointError(f"{arg}={path}: not a TorchScript archive ({err})") from err
        meta = _check_meta(path, meta, kind, arg)
        names = list(meta.get("inputs") or ["image"])
        run = _torchscript_runner(path, module, names, dev)
    return Network(
        kind=kind,
        path=path,
        backend=backend,
        sensors=str(meta.get("sensors", "none")),
        camera=meta.get("input"),
        net_args=dict(meta.get("net") or {}),
        label=str(meta.get("label", kind)),
        gyro_prior=uses_gyro_prior(meta.get("net")),
        imu_window=imu_window_of(meta.get("net")) if kind == "pose" else None,
        _run=run,
    )
