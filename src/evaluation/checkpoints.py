"""Rebuild a trained LightningModule from its checkpoint and its run's saved config.

A training run folder holds ``.hydra/config.yaml`` (the composed config) beside ``checkpoints/``,
so the model is rebuilt with ``hydra.utils.instantiate(cfg.model)`` and the weights loaded from the
Lightning checkpoint, read with ``torch.load(..., weights_only=True)`` (no arbitrary code runs
while loading). Any experiment's checkpoint thus loads without repeating its overrides.

What is checked, each with a message naming the file and what does not match:

- the checkpoint's kind: a depth checkpoint given as ``pose_ckpt`` or the other way round;
- the IMU sensors: the run config's ``model.sensors``, the checkpoint's ``hyper_parameters`` and the
  sensors the eval asks for (``sensors=...``, optional); that the data holds those IMU channels is
  checked by ``src.evaluation.runner.check_imu``;
- the image size the model was trained on (the run's ``data.prepare.resolution``, or the size of
  its processed training folder when that is on disk) against the eval data.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from src.evaluation.labels import method_label
from src.utils.errors import InputNotFoundError, UserError

log = logging.getLogger(__name__)

__all__ = [
    "CheckpointError",
    "LoadedModel",
    "load_checkpoint_model",
    "run_dir_of",
    "safe_load_checkpoint",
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
        run_dir: the training run folder.
        config: the run's composed config.
        sensors: IMU setting (``"none"``, ``"acc"``, ``"gyr"``, ``"full"``; ``"none"`` for depth).
        train_size: ``(W, H)`` of the training images, or None when unknown.
        label: table column name (``SMARSC``, ``Full``, ``Gyr.``, ... or ``RsDepthNet``).
    """

    module: torch.nn.Module
    kind: str
    ckpt: Path
    run_dir: Path
    config: DictConfig
    sensors: str
    train_size: tuple[int, int] | None
    label: str


def run_dir_of(ckpt: Path) -> Path:
    """The run folder of a checkpoint: the first parent holding ``.hydra/config.yaml``."""
    for parent in ckpt.parents:
        if (parent / ".hydra" / "config.yaml").is_file():
            return parent
    raise CheckpointError(
        f"{ckpt}: no .hydra/config.yaml in any parent folder; the model is rebuilt from the "
        "training run's saved config (<run>/.hydra/config.yaml beside <run>/checkpoints/)"
    )


def safe_load_checkpoint(ckpt: Path) -> dict[str, Any]:
    """``torch.load(weights_only=True)``, allowing OmegaConf containers in the hyper-parameters
    (a LightningModule that saves Hydra's DictConfig / ListConfig arguments as they are)."""
    from collections import defaultdict

    from omegaconf import ListConfig
    from omegaconf.base import ContainerMetadata, Metadata
    from omegaconf.nodes import AnyNode

    safe = [DictConfig, ListConfig, ContainerMetadata, Metadata, AnyNode, Any, defaultdict]
    safe += [dict, list, int]
    try:
        with torch.serialization.safe_globals(safe):
            data = torch.load(ckpt, map_location="cpu", weights_only=True)
    except Exception as err:  # unpickling refusals and corrupt files
        raise CheckpointError(
            f"{ckpt}: cannot be read as a weights-only checkpoint ({err})"
        ) from err
    if not isinstance(data, dict) or "state_dict" not in data:
        raise CheckpointError(f"{ckpt}: not a Lightning checkpoint (no state_dict)")
    return data


def _train_size(cfg: DictConfig) -> tuple[int, int] | None:
    res = OmegaConf.select(cfg, "data.prepare.resolution", default=None)
    if res is not None:
        return int(res[0]), int(res[1])
    root = OmegaConf.select(cfg, "data.root", default=None, throw_on_missing=False)
    if root is None:
        return None
    try:
        from src.data.processed import find_processed_sequences, open_processed_sequence

        seqs = find_processed_sequences(str(root))
        seq = open_processed_sequence(next(iter(seqs.values())), require=())
        return seq.width, seq.height
    except (ValueError, OSError, StopIteration):
        return None


def load_checkpoint_model(
    ckpt: str | Path,
    kind: str,
    arg: str,
    sensors: str | None = None,
    image_size: tuple[int, int] | None = None,
    device: str | torch.device = "cpu",
) -> LoadedModel:
    """Rebuild and load a checkpoint, checking that it is what the eval expects.

    Args:
        ckpt: the ``.ckpt`` file.
        kind: ``"pose"`` or ``"depth"``.
        arg: the config key it came from (``pose_ckpt``), used in messages.
        sensors: the IMU setting asked for, or None (take the checkpoint's).
        image_size: ``(W, H)`` of the eval data, or None (no check).
        device: where to put the model.

    Raises:
        FileNotFoundError: ``ckpt`` does not exist.
        CheckpointError: wrong kind, sensors or image size; unreadable file; no run config.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {list(KINDS)}, got {kind!r}")
    ckpt = Path(ckpt).expanduser()
    if not ckpt.is_file():
        raise InputNotFoundError(f"{arg}={ckpt}: checkpoint file does not exist")
    run_dir = run_dir_of(ckpt.resolve())
    cfg_path = run_dir / ".hydra" / "config.yaml"
    cfg = OmegaConf.load(cfg_path)
    target = OmegaConf.select(cfg, "model._target_", default=None)
    if target != KINDS[kind]:
        other = next((k for k, t in KINDS.items() if t == target), None)
        hint = f" (a {other} checkpoint: give it as {other}_ckpt=...)" if other else ""
        raise CheckpointError(
            f"{arg}={ckpt} is a {target} checkpoint{hint} (model._target_ in {cfg_path}); "
            f"{arg} needs {_KIND_NAMES[kind]} checkpoint ({KINDS[kind]})"
        )
    data = safe_load_checkpoint(ckpt)
    hp = dict(data.get("hyper_parameters") or {})
    cfg_sensors = str(OmegaConf.select(cfg, "model.sensors", default="none"))
    ck_sensors = hp.get("sensors", cfg_sensors)
    if kind == "pose" and ck_sensors is not None and str(ck_sensors) != cfg_sensors:
        raise CheckpointError(
            f"{arg}={ckpt}: hyper_parameters say sensors={ck_sensors!r} but {cfg_path} has "
            f"model.sensors={cfg_sensors!r}"
        )
    model_sensors = cfg_sensors if kind == "pose" else "none"
    if sensors is not None and kind == "pose" and str(sensors) != model_sensors:
        raise CheckpointError(
            f"{arg}={ckpt} was trained with sensors={model_sensors!r} (model.sensors in "
            f"{cfg_path}) but the eval asks for sensors={sensors!r}"
        )
    train_size = _train_size(cfg)
    if image_size is not None and train_size is not None and tuple(image_size) != train_size:
        raise CheckpointError(
            f"{arg}={ckpt} was trained on {train_size[0]}x{train_size[1]} images (data of "
            f"{cfg_path}) but the eval data has {image_size[0]}x{image_size[1]} (W x H)"
        )
    model_cfg = OmegaConf.to_container(cfg.model, resolve=True)
    # the weights come from the checkpoint: never fetch initial backbone weights
    if "backbone_weights" in model_cfg:
        model_cfg["backbone_weights"] = None
    if isinstance(model_cfg.get("net"), dict) and "backbone_weights" in model_cfg["net"]:
        model_cfg["net"]["backbone_weights"] = None
    module = hydra.utils.instantiate(model_cfg)
    missing, unexpected = module.load_state_dict(data["state_dict"], strict=False)
    if missing or unexpected:
        raise CheckpointError(
            f"{arg}={ckpt}: its weights do not fit the model of {cfg_path}: missing "
            f"{sorted(missing)[:5]}, unexpected {sorted(unexpected)[:5]}"
        )
    module.eval().to(device)
    label = method_label({"model": model_cfg}) if kind == "pose" else "RsDepthNet"
    log.info(f"{arg}: {target} ({label}) from {ckpt}")
    return LoadedModel(
        module=module,
        kind=kind,
        ckpt=ckpt,
        run_dir=run_dir,
        config=cfg,
        sensors=model_sensors,
        train_size=train_size,
        label=label,
    )
