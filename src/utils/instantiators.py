"""Build objects from their Hydra config nodes: one object (naming a misspelled option), and the
Lightning callbacks and loggers of their config groups."""

from __future__ import annotations

import difflib
import inspect
import re
from typing import Any

import hydra
from hydra.errors import InstantiationException
from lightning import Callback
from lightning.pytorch.loggers import Logger
from omegaconf import DictConfig

from src.utils.errors import UserError
from src.utils.pylogger import RankedLogger

log = RankedLogger(__name__)

_UNEXPECTED = re.compile(r"unexpected keyword argument '(\w+)'")
_TARGET = re.compile(r"Error in call to target '([\w.]+)'")
_FULL_KEY = re.compile(r"full_key: (\S+)")


def instantiate(cfg: Any, **kwargs: Any) -> Any:
    """``hydra.utils.instantiate``; an option the target does not take is a :class:`UserError`
    naming the config key and the closest options the target does take.

    Hydra answers a key that is not in the config with "use +key=value"; when the key was
    misspelled, the ``+`` form reaches the constructor as an unknown argument. This turns that
    ``TypeError`` into, e.g., ``trainer.gradient_clip: lightning...Trainer takes no option
    'gradient_clip'; did you mean trainer.gradient_clip_val?``.
    """
    try:
        return hydra.utils.instantiate(cfg, **kwargs)
    except InstantiationException as err:
        text = str(err)
        bad, target = _UNEXPECTED.search(text), _TARGET.search(text)
        if bad is None or target is None:
            raise
        where = _FULL_KEY.search(text)
        key = f"{where.group(1)}." if where else ""
        try:
            options = list(inspect.signature(hydra.utils.get_object(target.group(1))).parameters)
        except (ImportError, ValueError, TypeError):
            options = []
        close = difflib.get_close_matches(bad.group(1), options, n=3, cutoff=0.6)
        hint = (
            "; did you mean " + " or ".join(f"{key}{c}" for c in close) + "?"
            if close
            else f"; it takes: {', '.join(o for o in options if o not in ('self', 'kwargs'))}"
        )
        raise UserError(
            f"{key}{bad.group(1)}: {target.group(1)} takes no option {bad.group(1)!r}{hint}"
        ) from err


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
            obj = instantiate(conf)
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
