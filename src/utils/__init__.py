"""Shared helpers of the entry points: config instantiation, logging, the task wrapper.

The names below are imported on first use (PEP 562), so that the lower layers can use the light
modules of this package (``src.utils.errors``, ``src.utils.io``, ``src.utils.tables``) without
importing Lightning.
"""

from __future__ import annotations

import importlib
from typing import Any

from src.utils.resolvers import register_resolvers

register_resolvers()

_LAZY = {
    "RankedLogger": "src.utils.pylogger",
    "extras": "src.utils.utils",
    "get_metric_value": "src.utils.utils",
    "instantiate": "src.utils.instantiators",
    "instantiate_callbacks": "src.utils.instantiators",
    "instantiate_loggers": "src.utils.instantiators",
    "log_hyperparameters": "src.utils.logging_utils",
    "print_config_tree": "src.utils.rich_utils",
    "set_project_root": "src.utils.cli",
    "task_wrapper": "src.utils.utils",
    "write_metrics_json": "src.utils.utils",
    "write_run_info": "src.utils.utils",
}

__all__ = [*sorted(_LAZY), "register_resolvers"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'src.utils' has no attribute {name!r}")
