"""Correct your own rolling-shutter recording: ``python -m src.correct input=<recording>
out_dir=<dir> method=gyro|network|smarsc [pose_ckpt=<ckpt> depth_ckpt=<ckpt>]``.

Reads a TUM-RS ``dso/`` export, an EuRoC / ASL sequence with a Kalibr camchain or a WHU-style
sequence (``format=auto`` tells them apart) and writes ``out_dir/frames/<ns>.png``,
``camera.yaml``, ``times.txt`` and ``summary.json`` (``video=true``: a side by side MP4;
``export=euroc|dso``: the corrected sequence for a SLAM system). See conf/correct.yaml and the
README section "Correct your own recording". ``correct(cfg)`` is the plain task tests call.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from src.inference.stream import CorrectOptions
from src.utils import extras, set_project_root
from src.utils.cli import checked_command_line
from src.utils.errors import report_user_errors

set_project_root()
# conf/correct.yaml composes the stream's options with their defaults from their one home
ConfigStore.instance().store(name="correct_options", node=asdict(CorrectOptions()))


def correct(cfg: DictConfig) -> dict[str, Any]:
    """Run the correction ``cfg`` (the composed ``correct.yaml``) describes; returns the summary."""
    from src.inference.run import run_correct

    return run_correct(cfg)


@checked_command_line("correct")
@hydra.main(version_base="1.3", config_path="../conf", config_name="correct")
@report_user_errors
def main(cfg: DictConfig) -> None:
    """Hydra app of ``python -m src.correct``."""
    extras(cfg)
    correct(cfg)


if __name__ == "__main__":
    main()
