"""Column names of runs in the paper's tables (SMARSC, None, Acc., Gyr., Full).

Used by the evaluation (a loaded checkpoint's label) and by the sweep report (``src.report``), so
that both name a model the same way; library code, so that the evaluation never imports the report
entry point.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from src.utils.errors import UserError

__all__ = ["COLUMN_ORDER", "SENSOR_LABELS", "ReportError", "method_label", "read_yaml"]

SENSOR_LABELS = {"none": "None", "acc": "Acc.", "gyr": "Gyr.", "full": "Full"}
COLUMN_ORDER = ["SMARSC", "None", "Acc.", "Gyr.", "Full", "Gyro prior"]


class ReportError(UserError):
    """A run folder cannot be reported; the message names the folder or file."""


def read_yaml(path: Path) -> Any:
    """A run's YAML file (``.hydra/config.yaml``, ``overrides.yaml``); ReportError if unparsable."""
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ReportError(f"{path}: not valid YAML ({err})") from err


def method_label(config: dict[str, Any], overrides: Sequence[str] = ()) -> str:
    """Column name of a job from its composed config (``.hydra/config.yaml``) and overrides.

    VelocityNet -> ``SMARSC``; the fast variant's FastRsPoseNet -> ``Fast``; ImuWindowPoseNet ->
    ``IMU window``; an RsPoseNet with ``gyro_prior`` -> ``Gyro prior``; a pose model
    -> ``SENSOR_LABELS[model.sensors]`` (the override
    ``model.sensors=...`` wins over the config, as Hydra composed it anyway); a model without
    either -> its ``experiment`` override or the network class name. An eval job
    (``python -m src.eval``: ``pose_ckpt`` instead of ``model``) is named by the training run
    config of its pose checkpoint.
    """
    if "model" not in config and (config.get("pose_ckpt") or config.get("ckpt_path")):
        ckpt = Path(str(config.get("pose_ckpt") or config.get("ckpt_path")))
        for parent in ckpt.parents:
            run_cfg = parent / ".hydra" / "config.yaml"
            if run_cfg.is_file():
                return method_label(read_yaml(run_cfg) or {})
        raise ReportError(f"pose_ckpt={ckpt}: no training run config (.hydra/config.yaml) above it")
    model = config.get("model") or {}
    net = model.get("net") or {}
    target = str(net.get("_target_", model.get("_target_", "")))
    if "ImuWindowPoseNet" in target:  # src.models.components.imu_window_posenet (not the paper's)
        return "IMU window"
    if "VelocityNet" in target:
        return "SMARSC"
    given = [ov.lstrip("+~").partition("=")[::2] for ov in overrides]

    def last(keys: tuple[str, ...], default: Any) -> Any:  # the last override of keys wins
        return next((v for k, v in reversed(given) if k in keys), default)

    if "FastRsPoseNet" in target:
        return "Fast"
    if str(last(("model.net.gyro_prior",), net.get("gyro_prior"))).lower() == "true":
        return "Gyro prior"
    sensors = last(("model.sensors", "model.net.sensors"), model.get("sensors", net.get("sensors")))
    if sensors is not None:
        if str(sensors) not in SENSOR_LABELS:
            raise ReportError(f"model.sensors={sensors!r} is not one of {list(SENSOR_LABELS)}")
        return SENSOR_LABELS[str(sensors)]
    for ov in overrides:
        if ov.startswith("experiment="):
            return ov.split("=", 1)[1]
    return target.rsplit(".", 1)[-1] or "model"
