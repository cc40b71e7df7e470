"""Simulated-rig entry point: ``python -m src.simulate out_dir=data/sim_raw seqs=[1,2,3]
frames=120 seed=0 preset=handheld raw_resolution=[640,512]`` (``format=whu``, ``imu.*``,
``mocap.*``, any key of conf/simulate.yaml).

``simulate(cfg)`` is the plain task function tests call; ``main`` is the Hydra app.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from src.sim.config import SimConfig
from src.sim.record import record
from src.utils import RankedLogger, extras, set_project_root, task_wrapper
from src.utils.cli import checked_command_line
from src.utils.errors import report_user_errors

set_project_root()
log = RankedLogger(__name__)
# conf/simulate.yaml composes the simulator's defaults from their one home
ConfigStore.instance().store(name="sim_config", node=SimConfig().to_dict())

_NOT_SIM = ("paths", "extras", "hydra", "task_name", "local")


@task_wrapper
def simulate(cfg: DictConfig) -> list[Path]:
    """Record the sequences ``cfg`` describes (validated before anything is written).

    Args:
        cfg: the composed ``simulate.yaml`` config.

    Returns:
        The sequence folders.
    """
    settings = {
        k: OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
        for k, v in cfg.items()
        if k not in _NOT_SIM
    }
    sim_cfg = SimConfig.from_mapping(settings)
    log.info(
        f"Recording seqs {list(sim_cfg.seqs)} ({sim_cfg.frames} frames, preset {sim_cfg.preset}, "
        f"{sim_cfg.raw_resolution[0]}x{sim_cfg.raw_resolution[1]}, {sim_cfg.format}) "
        f"into {sim_cfg.out_dir}"
    )
    dirs = record(sim_cfg)
    for p in dirs:
        log.info(f"Done: {p}")
    return dirs


@checked_command_line("simulate")
@hydra.main(version_base="1.3", config_path="../conf", config_name="simulate")
@report_user_errors
def main(cfg: DictConfig) -> None:
    """Hydra app of ``python -m src.simulate``."""
    extras(cfg)
    simulate(cfg)


if __name__ == "__main__":
    main()
