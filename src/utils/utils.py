"""The task wrapper and small helpers shared by every entry point."""

from __future__ import annotations

import functools
import math
import os
import platform
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig

from src.utils.cli import PROJECT_ROOT
from src.utils.errors import find_user_error
from src.utils.io import save_json_atomic
from src.utils.pylogger import RankedLogger
from src.utils.rich_utils import print_config_tree

log = RankedLogger(__name__)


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


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", *args], cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def machine_info() -> dict[str, Any]:
    """What ran a job: host, CPU model and cores, platform, Python, torch and its threads."""
    cpu = platform.processor() or None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "host": platform.node(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
    }


@functools.cache
def code_version() -> dict[str, Any]:
    """The git commit of the checkout and whether tracked files had uncommitted changes, read on
    the first call and then kept: entry points call it when they are imported, so that every job of
    a long multirun records the code it runs, even if the checkout moves on meanwhile."""
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {
        "git_commit": _git("rev-parse", "HEAD"),
        "git_dirty": None if status is None else bool(status),
    }


def write_run_info(output_dir: str | Path, started: float, finished: float) -> Path:
    """Write ``<output_dir>/run_info.json``: the code (:func:`code_version`), the machine
    (:func:`machine_info`), the command line, the start, end and wall time (s) of the job
    (``time.time()`` values) and the machine's load average at the end (1, 5, 15 minutes: how
    busy a shared machine was), atomically.

    Returns:
        The path of the written file.
    """
    info = {
        **code_version(),
        "machine": machine_info(),
        "argv": sys.argv,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(started)),
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(finished)),
        "wall_s": round(finished - started, 3),
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }
    path = Path(output_dir) / "run_info.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    return save_json_atomic(path, info)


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
