"""The task wrapper and small helpers shared by every entry point."""

from __future__ import annotations

import functools
import math
import os
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig

from src.utils.errors import find_user_error
from src.utils.io import save_json_atomic
from src.utils.pylogger import RankedLogger
from src.utils.rich_utils import print_config_tree

log = RankedLogger(__name__)

PROJECT_ROOT = Path(__file__).resolve().parents[2]


def set_project_root() -> Path:
    """Point ``PROJECT_ROOT`` (used by ``conf/paths``) at the repository root unless already set."""
    os.environ.setdefault("PROJECT_ROOT", str(PROJECT_ROOT))
    return Path(os.environ["PROJECT_ROOT"])


def extras(cfg: DictConfig) -> None:
    """Apply ``cfg.extras``: silence warnings, print the config tree."""
    if not cfg.get("extras"):
        return
    if cfg.extras.get("ignore_warnings"):
        log.info("Silencing Python warnings (extras.ignore_warnings=true)")
        warnings.filterwarnings("ignore")
    if cfg.extras.get("print_config"):
        print_config_tree(cfg, resolve=True, save_to_file=True)


def _finish_wandb() -> None:
    try:
        import wandb
    except ImportError:  # pragma: no cover - wandb is a dependency
        return
    if wandb.run is not None:
        log.info("Closing the wandb run")
        wandb.finish()


def task_wrapper(task_func: Callable) -> Callable:
    """Wrap a task function so that failures are logged and the wandb run always closes.

    Closing the wandb run after every task makes each job of a Hydra multirun its own wandb run,
    also when a job fails (the failure is re-raised so sweepers see it). A known user error
    (:class:`src.utils.errors.UserError`) is logged as one line; any other failure with its
    traceback.
    """

    @functools.wraps(task_func)
    def wrap(cfg: DictConfig) -> Any:
        try:
            return task_func(cfg=cfg)
        except Exception as err:
            user = find_user_error(err)
            if user is None:
                log.exception("Task failed")
            else:  # a bad input, not a bug: one line, no traceback (src.utils.errors)
                log.error(f"Task failed: {user}")
            raise
        finally:
            out = cfg.get("paths", {}).get("output_dir")
            if out:
                log.info(f"Output dir: {out}")
            _finish_wandb()

    return wrap


def _to_float(value: Any) -> float | None:
    if isinstance(value, torch.Tensor):
        if value.numel() != 1:
            return None
        value = value.item()
    if isinstance(value, bool | int | float):
        return float(value)
    return None


def write_metrics_json(metrics: Mapping[str, Any], output_dir: str | Path) -> Path:
    """Write scalar metrics to ``<output_dir>/metrics.json`` (NaN/inf as null), atomically.

    Args:
        metrics: name -> scalar (float, int or one-element tensor); other values are skipped.
        output_dir: the run folder.

    Returns:
        The path of the written file.
    """
    clean: dict[str, float | None] = {}
    for name, value in sorted(metrics.items()):
        number = _to_float(value)
        if number is None:
            continue
        clean[name] = number if math.isfinite(number) else None
    path = Path(output_dir) / "metrics.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    return save_json_atomic(path, clean)


def get_metric_value(metric_dict: Mapping[str, Any], metric_name: str | None) -> float | None:
    """The value of ``metric_name`` (for sweepers); raises with the available names if absent."""
    if not metric_name:
        log.info("No optimized_metric set: returning nothing to the sweeper")
        return None
    if metric_name not in metric_dict:
        raise KeyError(
            f"optimized_metric '{metric_name}' was not logged; logged metrics: "
            f"{sorted(metric_dict)}. Check `optimized_metric` in the config."
        )
    value = _to_float(metric_dict[metric_name])
    log.info(f"Retrieved metric value: {metric_name}={value}")
    return value
