"""Build Lightning callbacks and loggers from their Hydra config groups."""

from __future__ import annotations

import hydra
from lightning import Callback
from lightning.pytorch.loggers import Logger
from omegaconf import DictConfig

from src.utils.pylogger import RankedLogger

log = RankedLogger(__name__)


def _instantiate_group(group_cfg: DictConfig | None, kind: str, base: type) -> list:
    if not group_cfg:
        log.info(f"No {kind} configured.")
        return []
    if not isinstance(group_cfg, DictConfig):
        raise TypeError(f"The {kind} config must be a mapping of name -> config, got {group_cfg!r}")
    objects = []
    for name, conf in group_cfg.items():
        if isinstance(conf, DictConfig) and "_target_" in conf:
            log.info(f"Instantiating {kind[:-1]} <{conf._target_}>")
            obj = hydra.utils.instantiate(conf)
            if not isinstance(obj, base):
                raise TypeError(f"{kind} entry '{name}' ({conf._target_}) is not a {base.__name__}")
            objects.append(obj)
    return objects


def instantiate_callbacks(callbacks_cfg: DictConfig | None) -> list[Callback]:
    """Instantiate every entry with a ``_target_`` of the ``callbacks`` group."""
    return _instantiate_group(callbacks_cfg, "callbacks", Callback)


def instantiate_loggers(logger_cfg: DictConfig | None) -> list[Logger]:
    """Instantiate every entry with a ``_target_`` of the ``logger`` group."""
    return _instantiate_group(logger_cfg, "loggers", Logger)
