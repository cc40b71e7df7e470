"""Correct your own rolling-shutter recording: ``python -m src.correct input=<recording>
out_dir=<dir> method=gyro|network|smarsc [pose_ckpt=<ckpt> depth_ckpt=<ckpt>]``.

Reads a TUM-RS ``dso/`` export, an EuRoC / ASL sequence with a Kalibr camchain or a WHU-style
sequence, a video with its gyro, a ROS bag (``format=auto`` tells them apart) and writes
``out_dir/frames/<ns>.png`` (19-digit stamps), ``camera.yaml``, ``times.txt`` and
``summary.json`` (``video=true``: a side by side MP4; ``export=euroc|dso|video|rosbag``: the
corrected sequence for a SLAM system or a player). See conf/correct.yaml and
docs/guide/correct.md. ``correct(cfg)`` is the plain task tests call.

``method=network`` takes any pose checkpoint (RsPoseNet, the fast variant, or the IMU-window model
ImuWindowPoseNet, ``model=imu_window``: trained by ``python -m src.train
experiment=beyond_gyro_imu_window`` or its causal ``..._causal``) with any depth checkpoint
(RsDepthNet or FastDepthNet), e.g. ``python -m src.correct input=<recording> out_dir=<dir>
method=network pose_ckpt=<imu_window run>/checkpoints/best.ckpt
depth_ckpt=<depth run>/checkpoints/best.ckpt``. The IMU-window model reads the IMU around each
frame from the recording (its accelerometer is required) and skips the frames whose window the
IMU does not cover (``summary.json``: ``frames_skipped`` with cause ``imu_window``, and
``imu_window``); ``src.inference.stream``.

This module imports nothing heavy: the options are checked (``src.inference.options``) before
torch, Lightning and OpenCV are loaded, so that a bad option is reported at once.
"""

from __future__ import annotations

from typing import Any

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from src.data.readers.options import store_input_config
from src.data.recording import open_input
from src.formats.recording import Recording
from src.inference.options import check_config, correct_defaults, needs_row_delay
from src.inference.sweep import expand_input_glob, job_out_dir
from src.utils.cli import checked_command_line, set_project_root
from src.utils.errors import report_user_errors

set_project_root()
# conf/correct.yaml composes the stream's and the video encoder's options with their defaults from
# their one home (src.inference.options)
ConfigStore.instance().store(name="correct_options", node=correct_defaults())
store_input_config()  # the input keys shared with src.calibrate (conf/correct.yaml composes them)


def correct(cfg: DictConfig, rec: Recording | None = None) -> dict[str, Any]:
    """Run the correction ``cfg`` (the composed ``correct.yaml``) describes; returns the summary.
    ``rec``: its recording, already opened (:func:`main` opens it before the heavy imports)."""
    from src.inference.run import run_correct

    return run_correct(cfg, rec)


@expand_input_glob  # --multirun input='<glob>': one job per matching recording
@checked_command_line("correct")
@hydra.main(version_base="1.3", config_path="../conf", config_name="correct")
@report_user_errors
def main(cfg: DictConfig) -> None:
    """Hydra app of ``python -m src.correct``: the options checked, then the run (a job of a
    ``--multirun`` writes into ``<out_dir>/<recording name>``, ``src.inference.sweep``)."""
    cfg.out_dir = job_out_dir(cfg)
    check_config(cfg)  # before the heavy imports, and so is the recording (no torch to open it)
    rec = open_input(cfg, require_row_delay=needs_row_delay(cfg))
    from src.utils import extras

    extras(cfg)
    correct(cfg, rec)


if __name__ == "__main__":
    main()
