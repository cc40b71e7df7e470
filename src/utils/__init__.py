"""Shared helpers of the entry points: config instantiation, logging, the task wrapper."""

from src.utils.instantiators import instantiate_callbacks, instantiate_loggers
from src.utils.logging_utils import log_hyperparameters
from src.utils.pylogger import RankedLogger
from src.utils.resolvers import register_resolvers
from src.utils.rich_utils import print_config_tree
from src.utils.utils import (
    extras,
    get_metric_value,
    set_project_root,
    task_wrapper,
    write_metrics_json,
    write_run_info,
)

register_resolvers()

__all__ = [
    "RankedLogger",
    "extras",
    "get_metric_value",
    "instantiate_callbacks",
    "instantiate_loggers",
    "log_hyperparameters",
    "print_config_tree",
    "register_resolvers",
    "set_project_root",
    "task_wrapper",
    "write_metrics_json",
    "write_run_info",
]
