"""Export a trained network: ``python -m src.export ckpt=<ckpt> format=onnx|torchscript
out=<file>``.

Writes the checkpoint's network (RsPoseNet, VelocityNet, ImuWindowPoseNet, RsDepthNet or
FastDepthNet) with a dynamic batch dimension (an ImuWindowPoseNet also takes ``row_delay_s`` and its
``imu_window``), its input camera and sensors in the file's metadata (``src.models.export``),
then runs it once on the exporting machine (onnxruntime / ``torch.jit``) against PyTorch and logs
the largest difference. ``python -m src.correct pose_ckpt=<pose.onnx> depth_ckpt=<depth.onnx>``
(``backend=onnx``, told by the suffix) uses the files. ``export(cfg)`` is the plain task tests call.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from src.inference.options import ExportOptions
from src.utils.cli import checked_command_line, set_project_root
from src.utils.errors import report_user_errors

set_project_root()
# conf/export.yaml composes the export's options with their defaults from their one home
ConfigStore.instance().store(name="export_options", node=asdict(ExportOptions()))


def export(cfg: DictConfig) -> dict[str, Any]:
    """Export the checkpoint ``cfg.ckpt`` (composed ``export.yaml``); returns the metadata written
    with ``max_abs_diff`` (exported vs PyTorch on the example input)."""
    from src.inference.model_export import run_export

    return run_export(cfg)


@checked_command_line("export")
@hydra.main(version_base="1.3", config_path="../conf", config_name="export")
@report_user_errors
def main(cfg: DictConfig) -> None:
    """Hydra app of ``python -m src.export``."""
    from src.utils import extras  # torch and Lightning: after the command-line check

    extras(cfg)
    export(cfg)


if __name__ == "__main__":
    main()
