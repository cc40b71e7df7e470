"""Evaluation entry point (paper §4.2-4.4).

``python -m src.eval pose_ckpt=<RsPoseNet, VelocityNet or ImuWindowPoseNet ckpt>
depth_ckpt=<RsDepthNet ckpt>``
runs the full test-time pipeline (predicted depth + predicted row poses -> flow via
``src.geometry.rs_to_gs_flow``) on every test sequence of ``data`` beside the reference methods
(gyro integration, oracle poses) and writes the paper's Table 2 (``results.md``, ``results.csv``),
``metrics.json``, frames/s, the corrected GS images and the downstream odometry check into the run
folder. ``depth=gt`` uses the ground-truth depth (isolates the pose network);
``+compare.<name>=<ckpt>`` adds more pose checkpoints as columns;
``experiment=generalization_whu`` evaluates on WHU-style sequences (paper §4.4). An
ImuWindowPoseNet reads the IMU around each frame from the raw recordings the test sequences were
processed from (``raw_dir=``, default ``data.imu_window.raw_dir`` or the simulated data's
``raw_dir``; ``src.evaluation.runner.sequence_windows``).

Models are rebuilt from their training run's saved config (``.hydra/config.yaml`` beside
``checkpoints/``), so no training override has to be repeated. ``evaluate(cfg)`` is a plain
function that tests call with a composed config.
"""

from __future__ import annotations

from typing import Any

import hydra
from omegaconf import DictConfig

from src.utils.cli import checked_command_line, set_project_root
from src.utils.errors import report_user_errors

set_project_root()


def evaluate(cfg: DictConfig) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run the evaluation configured by ``conf/eval.yaml``.

    Torch and Lightning are imported here, not with the module: a refused command line
    (src/utils/cli.py) answers before them.

    Args:
        cfg: the composed config.

    Returns:
        ``(metrics, objects)``; the metrics are also written to ``<run folder>/metrics.json``.
    """
    from src.utils import task_wrapper

    return task_wrapper(_evaluate)(cfg)


def _evaluate(cfg: DictConfig) -> tuple[dict[str, Any], dict[str, Any]]:
    from src.utils import write_metrics_json

    if cfg.get("whu"):
        from src.evaluation.generalization import run_generalization as task
    else:
        from src.evaluation.runner import run_eval as task
    metrics, objects = task(cfg)
    write_metrics_json(metrics, cfg.paths.output_dir)
    return metrics, objects


@checked_command_line("eval")
@hydra.main(version_base="1.3", config_path="../conf", config_name="eval")
@report_user_errors
def main(cfg: DictConfig) -> None:
    """Hydra app of ``python -m src.eval``."""
    from src.utils import extras

    extras(cfg)
    evaluate(cfg)


if __name__ == "__main__":
    main()
