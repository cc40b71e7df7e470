"""Rebuild a trained LightningModule from its checkpoint alone (or, for older checkpoints, with
its run's saved config).

A checkpoint saved by this project's LightningModules holds a *model spec* in its
hyper-parameters (``src.models.spec``): the LightningModule class, the network's constructor
arguments and the input camera of its training images. The model is rebuilt from that spec; the
``.hydra/`` folder of the run is not needed. Checkpoints saved before the spec existed are rebuilt
as before from the run folder's ``.hydra/config.yaml`` (``hydra.utils.instantiate(cfg.model)``),
their input camera from the processed training folder when it is still on disk. Either way the
weights are read with ``torch.load(..., weights_only=True)`` (no arbitrary code runs while
loading) and the network is built without initial backbone weights (the checkpoint's follow; no
"random initialisation" message).

What is checked, each with a message naming the file and what does not match:

- the checkpoint's kind: a depth checkpoint given as ``pose_ckpt`` or the other way round;
- the IMU sensors: the checkpoint's (spec or run config, and its ``hyper_parameters``) and the
  sensors the caller asks for (``sensors=...``, optional); that the data holds those IMU channels
  is checked by ``src.evaluation.runner.check_imu``;
- the image size the model was trained on (the spec's input camera, the run's
  ``data.prepare.resolution``, or the size of its processed training folder when that is on disk)
  against the eval data.
"""

from __future__ import annotations

import importlib
import inspect
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import hydra
import lightning as L
import torch
from omegaconf import DictConfig, OmegaConf

from src.models.components.backbone import weights_follow
from src.models.labels import method_label
from src.models.shipped import is_shipped, shipped_path
from src.models.spec import SPEC_KEY, SPEC_VERSION, model_spec, plain
from src.utils.errors import InputNotFoundError, UserError
from src.utils.io import atomic_write

log = logging.getLogger(__name__)

__all__ = [
    "CheckpointError",
    "CheckpointFile",
    "LoadedModel",
    "load_checkpoint_model",
    "read_checkpoint",
    "run_dir_of",
    "safe_load_checkpoint",
    "save_checkpoint",
]

POSE_TARGET = "src.models.pose_module.RsPoseLitModule"
DEPTH_TARGET = "src.models.depth_module.RsDepthLitModule"
KINDS = {"pose": POSE_TARGET, "depth": DEPTH_TARGET}
_KIND_NAMES = {"pose": "an RsPoseNet or VelocityNet", "depth": "an RsDepthNet"}


class CheckpointError(UserError):
    """A checkpoint cannot be used as asked; the message names the file and the mismatch."""


@dataclass
class LoadedModel:
    """A rebuilt model in eval mode.

    Attributes:
        module: the LightningModule (``RsPoseLitModule`` or ``RsDepthLitModule``).
        kind: ``"pose"`` or ``"depth"``.
        ckpt: checkpoint path.
        run_dir: the training run folder, or None (a self-contained checkpoint without one).
        config: ``{"model": <the model config>}`` (spec) or the run's composed config (.hydra).
        sensors: IMU setting (``"none"``, ``"acc"``, ``"gyr"``, ``"full"``; ``"none"`` for depth).
        train_size: ``(W, H)`` of the training images, or None when unknown.
        label: table column name (``SMARSC``, ``Full``, ``Gyr.``, ... or ``RsDepthNet``).
        camera: the input camera of the training images (``width``, ``height``, ``intrinsics``
            [fx, fy, cx, cy], ``row_delay_s`` or None), or None when unknown.
        net_args: the network's constructor arguments (``_target_`` included).
        source: ``"spec"`` (rebuilt from the checkpoint alone) or ``".hydra"`` (run config).
    """

    module: torch.nn.Module
    kind: str
    ckpt: Path
    run_dir: Path | None
    config: DictConfig
    sensors: str
    train_size: tuple[int, int] | None
    label: str
    camera: dict[str, Any] | None = None
    net_args: dict[str, Any] | None = None
    source: str = "spec"

    @property
    def net(self) -> torch.nn.Module:
        """The network itself (``module.net``)."""
        return self.module.net


def run_dir_of(ckpt: Path) -> Path:
    """The run folder of a checkpoint: the first parent holding ``.hydra/config.yaml``."""
    for parent in ckpt.parents:
        if (parent / ".hydra" / "config.yaml").is_file():
            return parent
    raise CheckpointError(
        f"{ckpt}: no model spec in its hyper-parameters and no .hydra/config.yaml in any parent "
        "folder; a checkpoint of an older run is rebuilt from the training run's saved config "
        "(<run>/.hydra/config.yaml beside <run>/checkpoints/)"
    )


def safe_load_checkpoint(ckpt: Path, arg: str | None = None) -> dict[str, Any]:
    """``torch.load(weights_only=True)``, allowing OmegaConf containers in the hyper-parameters
    (a LightningModule that saves Hydra's DictConfig / ListConfig arguments as they are); the
    tensors are memory-mapped (a resumable ``last.ckpt`` is read without copying it). ``arg``:
    the setting the file came from (``pose_ckpt``), for messages.

    Raises:
        CheckpointError: an object outside the allow-list, a truncated or corrupt file, no
            ``state_dict``.
    """
    from collections import defaultdict

    from omegaconf import ListConfig
    from omegaconf.base import ContainerMetadata, Metadata
    from omegaconf.nodes import AnyNode

    safe = [DictConfig, ListConfig, ContainerMetadata, Metadata, AnyNode, Any, defaultdict]
    safe += [dict, list, int]
    try:
        with torch.serialization.safe_globals(safe):
            data = torch.load(ckpt, map_location="cpu", weights_only=True, mmap=True)
    except Exception as err:  # unpickling refusals and corrupt files
        name = f"{arg}={ckpt}" if arg else str(ckpt)
        text = str(err).split(". This is an internal miniz error")[0]
        if "zip archive" in text or "central directory" in text:  # its end is missing
            size = ckpt.stat().st_size if ckpt.is_file() else 0
            raise CheckpointError(
                f"{name}: truncated or damaged ({size} bytes, not a complete checkpoint file: "
                f"{text}); copy it again or re-save it from its training run"
            ) from err
        raise CheckpointError(
            f"{name}: cannot be read as a weights-only checkpoint ({text})"
        ) from err
    if not isinstance(data, dict) or "state_dict" not in data:
        name = f"{arg}={ckpt}" if arg else str(ckpt)
        raise CheckpointError(f"{name}: not a Lightning checkpoint (no state_dict)")
    return data


@dataclass(frozen=True)
class CheckpointFile:
    """A checkpoint read once (:func:`read_checkpoint`): its data and what it holds.

    Attributes:
        path: the file.
        data: its content (weights only: no code ran while reading it).
        target: the LightningModule class (from the model spec, or from the run's config for a
            checkpoint saved before the spec existed), or None when neither says.
        kind: ``"pose"`` or ``"depth"`` (:data:`KINDS`), or None for another class.
        spec: the model spec (``src.models.spec``), or None (an older checkpoint).
        run_dir, run_config, run_config_path: the training run folder and its composed config
            (older checkpoints only; None otherwise, or when no ``.hydra/`` is above the file:
            then ``target`` and ``kind`` are None and :func:`load_checkpoint_model` refuses it).
    """

    path: Path
    data: dict[str, Any]
    target: str | None
    kind: str | None
    spec: dict[str, Any] | None = None
    run_dir: Path | None = None
    run_config: DictConfig | None = None
    run_config_path: Path | None = None

    @property
    def where(self) -> str:
        """Where the model class was read (for messages)."""
        return "its model spec" if self.spec is not None else str(self.run_config_path)

    @property
    def resumable(self) -> bool:
        """Whether training can resume from it (it holds the optimiser states)."""
        return "optimizer_states" in self.data


def read_checkpoint(ckpt: str | Path, arg: str = "ckpt") -> CheckpointFile:
    """Read a checkpoint once, weights only, with its kind: the project's one checkpoint
    reader (``src.eval``, ``src.correct``, ``src.export``, ``src.train``'s resume check).

    Args:
        ckpt: the ``.ckpt`` file, or a shipped network's name (``shipped:depth``,
            :mod:`src.models.shipped`).
        arg: the setting it came from (``pose_ckpt``), for messages.

    Raises:
        InputNotFoundError: no such file.
        CheckpointError: unreadable as a weights-only Lightning checkpoint.
        UserError: a shipped name that is unknown, or whose file is missing or altered.
    """
    if is_shipped(ckpt):
        ckpt = shipped_path(str(ckpt), arg)
    ckpt = Path(ckpt).expanduser()
    if not ckpt.is_file():
        raise InputNotFoundError(f"{arg}={ckpt}: checkpoint file does not exist")
    data = safe_load_checkpoint(ckpt, arg)
    spec = (data.get("hyper_parameters") or {}).get(SPEC_KEY)
    run_dir = cfg = cfg_path = None
    if spec is not None:
        spec = plain(spec)
        target = spec.get("module")
    else:
        target = None
        try:
            run_dir = run_dir_of(ckpt.resolve())
        except CheckpointError:
            run_dir = None  # load_checkpoint_model says so; a resume check needs no model
        if run_dir is not None:
            cfg_path = run_dir / ".hydra" / "config.yaml"
            cfg = OmegaConf.load(cfg_path)
            target = OmegaConf.select(cfg, "model._target_", default=None)
    target = None if target is None else str(target)
    kind = next((k for k, t in KINDS.items() if t == target), None)
    return CheckpointFile(ckpt, data, target, kind, spec, run_dir, cfg, cfg_path)


def _train_camera(cfg: DictConfig) -> tuple[tuple[int, int] | None, dict[str, Any] | None]:
    """Training image size and input camera of an older run, from its config and data folder."""
    from src.models.spec import input_camera_of

    res = OmegaConf.select(cfg, "data.prepare.resolution", default=None)
    size = (int(res[0]), int(res[1])) if res is not None else None
    root = OmegaConf.select(cfg, "data.root", default=None, throw_on_missing=False)
    camera = None
    if root is not None:
        try:
            from src.data.processed import find_processed_sequences, open_processed_sequence

            seqs = find_processed_sequences(str(root))
            first = open_processed_sequence(next(iter(seqs.values())), require=())
            camera = input_camera_of([first])
        except (ValueError, OSError, StopIteration):
            camera = None
    if camera is not None:
        cam_size = (camera["width"], camera["height"])
        if size is not None and cam_size != size:
            camera = None  # the folder on disk is not (any more) the one trained on
        size = size or cam_size
    return size, camera


def _check_sensors(arg: str, ckpt: Path, where: str, model_sensors: str, sensors: str | None):
    if sensors is not None and str(sensors) != model_sensors:
        raise CheckpointError(
            f"{arg}={ckpt} was trained with sensors={model_sensors!r} ({where}) but the caller "
            f"asks for sensors={sensors!r}"
        )


def _import(target: str) -> type:
    module, _, name = target.rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as err:
        raise CheckpointError(f"model class {target!r} cannot be imported ({err})") from err


def _build_from_spec(
    arg: str, ckpt: Path, spec: Mapping[str, Any], hp: Mapping[str, Any]
) -> tuple[torch.nn.Module, dict[str, Any]]:
    """The LightningModule of a spec, built without initial backbone weights."""
    if int(spec.get("version", 0)) > SPEC_VERSION:
        raise CheckpointError(
            f"{arg}={ckpt}: model spec version {spec.get('version')} is newer than this code's "
            f"{SPEC_VERSION}; update the project"
        )
    net_args = dict(spec["net"])
    if "backbone_weights" in net_args:
        net_args["backbone_weights"] = None  # the weights come from the checkpoint
    with weights_follow():
        net = hydra.utils.instantiate(net_args)
    cls = _import(str(spec["module"]))
    params = inspect.signature(cls.__init__).parameters
    kwargs = {k: v for k, v in hp.items() if k in params and k not in ("self", "net")}
    if "backbone_weights" in kwargs:
        kwargs["backbone_weights"] = None
    return cls(net=net, **kwargs), net_args


def load_checkpoint_model(
    ckpt: str | Path | CheckpointFile,
    kind: str | None,
    arg: str,
    sensors: str | None = None,
    image_size: tuple[int, int] | None = None,
    device: str | torch.device = "cpu",
) -> LoadedModel:
    """Rebuild and load a checkpoint, checking that it is what the caller expects.

    Args:
        ckpt: the ``.ckpt`` file, or a :class:`CheckpointFile` already read (not read again).
        kind: ``"pose"`` or ``"depth"``, or None (the checkpoint's own, either of the two).
        arg: the config key it came from (``pose_ckpt``), used in messages.
        sensors: the IMU setting asked for, or None (take the checkpoint's).
        image_size: ``(W, H)`` of the eval data, or None (no check).
        device: where to put the model.

    Raises:
        InputNotFoundError: no such file.
        CheckpointError: wrong kind, sensors or image size; unreadable file; no model spec and
            no run config.
    """
    if kind is not None and kind not in KINDS:
        raise ValueError(f"kind must be one of {list(KINDS)}, got {kind!r}")
    file = ckpt if isinstance(ckpt, CheckpointFile) else read_checkpoint(ckpt, arg)
    if file.spec is None and file.run_dir is None:
        run_dir_of(file.path.resolve())  # raises: neither a model spec nor a run config
    ckpt, data, target, where = file.path, file.data, file.target, file.where
    if kind is None:
        if file.kind is None:
            raise CheckpointError(
                f"{arg}={ckpt}: a {target} checkpoint ({where}), not a pose or depth network"
            )
        kind = file.kind
    if target != KINDS[kind]:
        other = file.kind
        hint = f" (a {other} checkpoint: give it as {other}_ckpt=...)" if other else ""
        raise CheckpointError(
            f"{arg}={ckpt} is a {target} checkpoint{hint} (model class in {where}); "
            f"{arg} needs {_KIND_NAMES[kind]} checkpoint ({KINDS[kind]})"
        )
    hp = dict(data.get("hyper_parameters") or {})
    hp.pop(SPEC_KEY, None)
    spec, run_dir, cfg, cfg_path = file.spec, file.run_dir, file.run_config, file.run_config_path
    if spec is not None:
        module, net_args = _build_from_spec(arg, ckpt, spec, hp)
        model_sensors = str(getattr(module.net, "sensors", "none")) if kind == "pose" else "none"
        model_cfg = {"_target_": target, "sensors": model_sensors, "net": net_args}
        config = OmegaConf.create({"model": model_cfg})
        camera = spec.get("input")
        train_size = (int(camera["width"]), int(camera["height"])) if camera else None
        source = "spec"
    else:
        cfg_sensors = str(OmegaConf.select(cfg, "model.sensors", default="none"))
        ck_sensors = hp.get("sensors", cfg_sensors)
        if kind == "pose" and ck_sensors is not None and str(ck_sensors) != cfg_sensors:
            raise CheckpointError(
                f"{arg}={ckpt}: hyper_parameters say sensors={ck_sensors!r} but {cfg_path} has "
                f"model.sensors={cfg_sensors!r}"
            )
        model_sensors = cfg_sensors if kind == "pose" else "none"
        model_cfg = OmegaConf.to_container(cfg.model, resolve=True)
        # the weights come from the checkpoint: never fetch initial backbone weights
        if "backbone_weights" in model_cfg:
            model_cfg["backbone_weights"] = None
        if isinstance(model_cfg.get("net"), dict) and "backbone_weights" in model_cfg["net"]:
            model_cfg["net"]["backbone_weights"] = None
        with weights_follow():
            module = hydra.utils.instantiate(model_cfg)
        net_args = dict(getattr(module.net, "init_args", None) or model_cfg.get("net") or {})
        config = cfg
        train_size, camera = _train_camera(cfg)
        source = ".hydra"
    if kind == "pose":
        _check_sensors(arg, ckpt, where, model_sensors, sensors)
    if image_size is not None and train_size is not None and tuple(image_size) != train_size:
        raise CheckpointError(
            f"{arg}={ckpt} was trained on {train_size[0]}x{train_size[1]} images ({where}) but "
            f"the eval data has {image_size[0]}x{image_size[1]} (W x H)"
        )
    missing, unexpected = module.load_state_dict(data["state_dict"], strict=False)
    if missing or unexpected:
        raise CheckpointError(
            f"{arg}={ckpt}: its weights do not fit the model of {where}: missing "
            f"{sorted(missing)[:5]}, unexpected {sorted(unexpected)[:5]}"
        )
    module.eval().to(device)
    depth_net = str((model_cfg.get("net") or {}).get("_target_") or "RsDepthNet")
    label = method_label({"model": model_cfg}) if kind == "pose" else depth_net.rsplit(".")[-1]
    log.info(f"{arg}: {target} ({label}) from {ckpt} (rebuilt from {where})")
    return LoadedModel(
        module=module,
        kind=kind,
        ckpt=ckpt,
        run_dir=run_dir,
        config=config,
        sensors=model_sensors,
        train_size=train_size,
        label=label,
        camera=camera,
        net_args=net_args,
        source=source,
    )


def save_checkpoint(
    path: str | Path, module: L.LightningModule, camera: Mapping[str, Any] | None
) -> Path:
    """Write a self-contained checkpoint of ``module`` without a Trainer (e.g. random weights for
    a benchmark): its weights, its hyper-parameters and its model spec with ``camera`` (the
    input camera: ``width``, ``height``, ``intrinsics``, ``row_delay_s``). It loads like a
    Lightning checkpoint (:func:`load_checkpoint_model`, ``LightningModule.load_from_checkpoint``
    with ``net=``).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    hparams = plain(dict(module.hparams))
    hparams[SPEC_KEY] = model_spec(module, camera=camera or None)
    if not camera:
        hparams[SPEC_KEY]["input"] = None
    data = {
        "state_dict": module.state_dict(),
        "hyper_parameters": hparams,
        "pytorch-lightning_version": L.__version__,
    }

    atomic_write(path, lambda f: torch.save(data, f))
    return path
