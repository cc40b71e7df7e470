"""Evaluation entry point: ``python -m src.eval ckpt_path=<checkpoint> [overrides]``.

``evaluate(cfg)`` is a plain function that tests call with a composed config.
"""

from __future__ import annotations

from typing import Any

import hydra
from lightning import LightningDataModule, LightningModule, Trainer
from lightning.pytorch.loggers import Logger
from omegaconf import DictConfig

from src.utils import (
    RankedLogger,
    extras,
    instantiate_loggers,
    log_hyperparameters,
    set_project_root,
    task_wrapper,
    write_metrics_json,
)

set_project_root()
log = RankedLogger(__name__)


@task_wrapper
def evaluate(cfg: DictConfig) -> tuple[dict[str, Any], dict[str, Any]]:
    """Test the checkpoint ``cfg.ckpt_path`` on the datamodule's test split.

    Args:
        cfg: the composed ``eval.yaml`` config.

    Returns:
        ``(metrics, objects)``.
    """
    if not cfg.get("ckpt_path"):
        raise ValueError(
            "eval needs a checkpoint: python -m src.eval ckpt_path=<path/to/file.ckpt>"
        )

    datamodule: LightningDataModule = hydra.utils.instantiate(cfg.data)
    model: LightningModule = hydra.utils.instantiate(cfg.model)
    logger: list[Logger] = instantiate_loggers(cfg.get("logger"))
    trainer: Trainer = hydra.utils.instantiate(cfg.trainer, logger=logger)

    objects = {
        "cfg": cfg,
        "datamodule": datamodule,
        "model": model,
        "logger": logger,
        "trainer": trainer,
    }
    if logger:
        log_hyperparameters(objects)

    log.info(f"Testing checkpoint {cfg.ckpt_path}")
    trainer.test(model=model, datamodule=datamodule, ckpt_path=cfg.ckpt_path)
    metrics = dict(trainer.callback_metrics)
    if trainer.is_global_zero:
        write_metrics_json(metrics, cfg.paths.output_dir)
    return metrics, objects


@hydra.main(version_base="1.3", config_path="../conf", config_name="eval")
def main(cfg: DictConfig) -> None:
    """Hydra app of ``python -m src.eval``."""
    extras(cfg)
    evaluate(cfg)


if __name__ == "__main__":
    main()
