"""Calibrate a recording from its own images and gyroscope: ``python -m src.calibrate
input=<recording> out_dir=<dir>``.

Estimates the camera-IMU time offset (Kalibr's ``timeshift_cam_imu``), the rolling-shutter line
delay and readout direction, the gyro bias and, without ``T_cam_imu``, the IMU-to-camera rotation
(``src.calibration``; ``docs/calibration.md``), and writes ``camchain-imucam.yaml``,
``calibration.json`` and ``calibration.png`` into ``out_dir``. ``calibrate(cfg)`` is the plain task
tests call. ``python -m src.calibrate study=true`` measures the calibration against the
simulator's truth (``docs/results/calibration.md``).

As in ``src.correct``, this module imports nothing heavy: a missing input or out_dir and
``--help`` are answered before torch, Lightning and OpenCV are loaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig

from src.data.readers.options import store_input_config
from src.utils.cli import checked_command_line, set_project_root
from src.utils.errors import InputNotFoundError, UserError, report_user_errors

set_project_root()
store_input_config()  # the input keys shared with src.correct (conf/calibrate.yaml composes them)


def calibrate(cfg: DictConfig) -> dict[str, Any]:
    """Run the calibration ``cfg`` (the composed ``calibrate.yaml``) describes; returns the
    content of ``calibration.json`` (``study=true``: the simulated study's rows and goals,
    ``src.studies.calibration_study``)."""
    if cfg.get("study"):
        from src.studies.calibration_study import command_line, run_study

        return run_study(cfg.study_cfg, command_line())
    from src.calibration.run import run_calibrate

    return run_calibrate(cfg)


@checked_command_line("calibrate")
@hydra.main(version_base="1.3", config_path="../conf", config_name="calibrate")
@report_user_errors
def main(cfg: DictConfig) -> None:
    """Hydra app of ``python -m src.calibrate``: input and out_dir checked, then the run."""
    if not cfg.get("study"):  # before the heavy imports
        if not cfg.get("input"):
            raise UserError("give input=<recording folder or file>")
        if not Path(str(cfg.input)).expanduser().exists():
            raise InputNotFoundError(f"input={cfg.input}: not found")
        if not cfg.get("out_dir"):
            raise UserError("give out_dir=<folder for camchain-imucam.yaml, calibration.json>")
    from src.utils import extras

    extras(cfg)
    calibrate(cfg)


if __name__ == "__main__":
    main()
