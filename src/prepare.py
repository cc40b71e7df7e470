"""Dataset generation entry point (paper §3.1).

``python -m src.prepare raw_dir=data/sim_raw out_dir=data/sim_processed resolution=[320,256]``
(``seqs=[1,2]``, ``flow=raft flow.weights=<file>``, ``verify=true``, any option of
conf/prepare.yaml). ``prepare(cfg)`` is the plain task function tests call; ``main`` is the Hydra
app.
"""

from __future__ import annotations

from dataclasses import asdict, fields
from typing import Any

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from src.data.prepare import RESOLUTION, PrepareOptions, prepare_dataset
from src.evaluation.verify import verify_dataset
from src.utils import RankedLogger, extras, set_project_root, task_wrapper
from src.utils.cli import checked_command_line
from src.utils.errors import report_user_errors

set_project_root()
log = RankedLogger(__name__)
# conf/prepare.yaml composes the processing options' defaults (and the output size's) from their
# one home
ConfigStore.instance().store(
    name="prepare_options", node={**asdict(PrepareOptions()), "resolution": list(RESOLUTION)}
)


@task_wrapper
def prepare(cfg: DictConfig) -> dict[str, Any]:
    """Process the raw sequences of ``cfg.raw_dir`` into ``cfg.out_dir`` (and verify if asked).

    Args:
        cfg: the composed ``prepare.yaml`` config.

    Returns:
        ``{"summaries": {seq: summary dict}, "verify": report dict or None}``.
    """
    opts = {f.name: cfg[f.name] for f in fields(PrepareOptions) if f.name in cfg}
    seqs = None if cfg.get("seqs") is None else list(cfg.seqs)
    flow = OmegaConf.to_container(cfg.flow, resolve=True)
    log.info(f"Preparing {cfg.raw_dir} -> {cfg.out_dir} at {list(cfg.resolution)}")
    summaries = prepare_dataset(
        cfg.raw_dir,
        cfg.out_dir,
        resolution=tuple(cfg.resolution),
        seqs=seqs,
        flow=flow,
        progress=bool(cfg.get("progress", True)),
        **opts,
    )
    report = None
    if cfg.get("verify"):
        report = verify_dataset(
            cfg.raw_dir,
            cfg.out_dir,
            seqs=list(summaries),
            image_frames=int(cfg.get("verify_image_frames", 2)),
        )
        log.info(f"Verification report: {cfg.out_dir}/verify_report.md")
    return {"summaries": {k: v.as_dict() for k, v in summaries.items()}, "verify": report}


@checked_command_line("prepare")
@hydra.main(version_base="1.3", config_path="../conf", config_name="prepare")
@report_user_errors
def main(cfg: DictConfig) -> None:
    """Hydra app of ``python -m src.prepare``."""
    extras(cfg)
    prepare(cfg)


if __name__ == "__main__":
    main()
