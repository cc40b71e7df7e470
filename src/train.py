"""Training entry point: ``python -m src.train [overrides]``.

``train(cfg)`` is a plain function (tests call it with a composed config); ``main`` is the Hydra
app, which returns the optimised metric so that sweepers (multirun, Optuna) can use it.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf, open_dict

from src.utils.cli import checked_command_line, set_project_root
from src.utils.errors import UserError, report_user_errors

if TYPE_CHECKING:
    from lightning import Callback, LightningDataModule, LightningModule, Trainer
    from lightning.pytorch.loggers import Logger

set_project_root()


def check_runnable(cfg: DictConfig) -> None:
    """Refuse, before anything is built, a config that ``src.train`` cannot run as asked.

    Raises:
        UserError: an evaluation-only experiment (``eval_only: true``, e.g.
            ``experiment=generalization_whu``), or training resumed from a weights-only
            checkpoint (``checkpoints/best.ckpt``: no optimiser state to resume).
    """
    if cfg.get("eval_only"):
        name = OmegaConf.select(cfg, "hydra.runtime.choices.experiment", default=None)
        if name is None and HydraConfig.initialized():
            name = HydraConfig.get().runtime.choices.get("experiment")
        raise UserError(
            f"experiment={name or '<this experiment>'} is an evaluation experiment: it trains "
            f"nothing. Run it with: python -m src.eval experiment={name or '<name>'} "
            "pose_ckpt=<ckpt> depth_ckpt=<ckpt>"
        )
    ckpt = cfg.get("ckpt_path")
    if cfg.get("train") and ckpt and Path(str(ckpt)).is_file():
        from src.models.checkpoints import read_checkpoint  # weights only: no code runs

        if not read_checkpoint(ckpt, "ckpt_path").resumable:
            raise UserError(
                f"ckpt_path={ckpt} holds weights only (a best checkpoint): training cannot resume "
                "from it. Resume from <run>/checkpoints/last.ckpt, or test it with train=false"
            )


def train(cfg: DictConfig) -> tuple[dict[str, Any], dict[str, Any]]:
    """Train (and optionally test) the model the config describes.

    Args:
        cfg: the composed ``train.yaml`` config.

    Writes ``metrics.json`` and ``run_info.json`` (commit, machine, wall time) to the run folder.
    Lightning and torch are imported here, not with the module: a refused command line
    (src/utils/cli.py) answers before them.

    Returns:
        ``(metrics, objects)``: every metric logged by fit and test, and the instantiated objects.
    """
    from src.utils import task_wrapper

    return task_wrapper(_train)(cfg)


def _train(cfg: DictConfig) -> tuple[dict[str, Any], dict[str, Any]]:
    import lightning as L
    import torch

    from src.utils import (
        RankedLogger,
        instantiate,
        instantiate_callbacks,
        instantiate_loggers,
        log_hyperparameters,
        write_metrics_json,
        write_run_info,
    )

    log = RankedLogger(__name__)
    check_runnable(cfg)
    started = time.time()
    if cfg.get("seed") is not None:
        L.seed_everything(cfg.seed, workers=True)
    if cfg.get("torch_threads"):
        torch.set_num_threads(int(cfg.torch_threads))

    log.info(f"Instantiating datamodule <{cfg.data._target_}>")
    datamodule: LightningDataModule = instantiate(cfg.data)

    if not cfg.get("train") and cfg.get("ckpt_path") and "backbone_weights" in cfg.model:
        # testing a checkpoint: its weights replace the initial ones, so none are fetched
        with open_dict(cfg):
            cfg.model.backbone_weights = "random"
    log.info(f"Instantiating model <{cfg.model._target_}>")
    model: LightningModule = instantiate(cfg.model)

    callbacks: list[Callback] = instantiate_callbacks(cfg.get("callbacks"))
    logger: list[Logger] = instantiate_loggers(cfg.get("logger"))

    log.info(f"Instantiating trainer <{cfg.trainer._target_}>")
    trainer: Trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=logger)

    objects = {
        "cfg": cfg,
        "datamodule": datamodule,
        "model": model,
        "callbacks": callbacks,
        "logger": logger,
        "trainer": trainer,
    }
    if logger:
        log_hyperparameters(objects)

    if cfg.get("train"):
        log.info("Starting training")
        trainer.fit(model=model, datamodule=datamodule, ckpt_path=cfg.get("ckpt_path"))
    train_metrics = dict(trainer.callback_metrics)

    if cfg.get("test"):
        log.info("Starting testing")
        ckpt_path = None
        if not cfg.get("train"):
            ckpt_path = cfg.get("ckpt_path")  # test a trained checkpoint (e.g. data=whu)
        elif trainer.checkpoint_callback is not None:
            ckpt_path = trainer.checkpoint_callback.best_model_path or None
        if ckpt_path is None:
            log.warning("No best checkpoint found: testing the current weights")
        trainer.test(model=model, datamodule=datamodule, ckpt_path=ckpt_path)
        log.info(f"Tested checkpoint: {ckpt_path}")
    test_metrics = dict(trainer.callback_metrics)

    metrics = {**train_metrics, **test_metrics}
    splits = getattr(datamodule, "splits", None) or {}
    if "train" in splits:  # the data size of the run (learning curves over data.train_frames)
        metrics["data/train_frames"] = len(splits["train"])
    if trainer.is_global_zero:
        path = write_metrics_json(metrics, cfg.paths.output_dir)
        log.info(f"Metrics written to {path}")
        write_run_info(cfg.paths.output_dir, started, time.time())
    return metrics, objects


@checked_command_line("train")
@hydra.main(version_base="1.3", config_path="../conf", config_name="train")
@report_user_errors
def main(cfg: DictConfig) -> float | None:
    """Hydra app of ``python -m src.train``; returns ``cfg.optimized_metric`` for sweepers."""
    from src.utils import extras, get_metric_value, hydra_ddp
    from src.utils.utils import code_version

    code_version()  # the commit of the code this process runs (recorded in every run_info.json)
    # DDP ranks of a multirun job start that job only, not the whole sweep again
    hydra_ddp.install()
    check_runnable(cfg)  # before the task wrapper: a refusal is one line, not a failed task
    extras(cfg)
    with hydra_ddp.job_scope():
        metrics, _ = train(cfg)
    # the metric a sweeper optimises is a training one: a test-only run (train=false) returns none
    return get_metric_value(metrics, cfg.get("optimized_metric")) if cfg.get("train") else None


if __name__ == "__main__":
    main()
