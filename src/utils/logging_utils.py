"""Send the run's config and model size to every logger."""

from __future__ import annotations

from typing import Any

from lightning.pytorch.utilities import rank_zero_only
from omegaconf import OmegaConf

from src.utils.pylogger import RankedLogger

log = RankedLogger(__name__)


@rank_zero_only
def log_hyperparameters(object_dict: dict[str, Any]) -> None:
    """Log the whole config plus parameter counts to the trainer's loggers.

    Args:
        object_dict: at least ``cfg``, ``model`` and ``trainer``.
    """
    cfg = OmegaConf.to_container(object_dict["cfg"], resolve=True)
    model = object_dict["model"]
    trainer = object_dict["trainer"]
    if not trainer.logger:
        log.warning("No logger configured: hyper-parameters are not logged.")
        return
    hparams = dict(cfg)
    hparams["model/params/total"] = sum(p.numel() for p in model.parameters())
    hparams["model/params/trainable"] = sum(
        p.numel() for p in model.parameters() if p.requires_grad
    )
    hparams["model/params/non_trainable"] = sum(
        p.numel() for p in model.parameters() if not p.requires_grad
    )
    for logger in trainer.loggers:
        logger.log_hyperparams(hparams)
