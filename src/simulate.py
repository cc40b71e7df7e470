"""Simulated-rig entry point: ``python -m src.simulate out_dir=data/sim_raw seqs=[1,2,3]
frames=120 seed=0 preset=handheld raw_resolution=[640,512]`` (``format=whu``, ``imu.*``,
``mocap.*``, any key of conf/simulate.yaml); ``motion.gyro_log=<file>`` replays a recorded
gyroscope (:func:`read_gyro_log`) over a room textured with ``photos`` (docs/simulator.md).

``simulate(cfg)`` is the plain task function tests call; ``main`` is the Hydra app.
"""

from __future__ import annotations

from pathlib import Path

import hydra
import numpy as np
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from src.data.recording import find_input, open_recording
from src.data.video.recording import camera_orientation, find_gyro_log
from src.data.video.telemetry import read_telemetry
from src.sim.config import SimConfig
from src.sim.record import record
from src.sim.trajectory import GyroLog
from src.utils import RankedLogger, extras, set_project_root, task_wrapper
from src.utils.cli import checked_command_line
from src.utils.errors import UserError, report_user_errors

set_project_root()
log = RankedLogger(__name__)
# conf/simulate.yaml composes the simulator's defaults from their one home
ConfigStore.instance().store(name="sim_config", node=SimConfig().to_dict())

_NOT_SIM = ("paths", "extras", "hydra", "task_name", "local")
# the photographs of a replay's room when photos= is not given (in the repository)
REPLAY_PHOTOS = Path("samples/phone-cc9pro-car/frames")


def read_gyro_log(path: str | Path) -> GyroLog:
    """The gyroscope of ``path`` in its camera's frame: a Gyroflow ``.gcsv`` (Gyroflow's axes)
    or a video's telemetry (its camera model's axes: ``src.data.video.recording
    .camera_orientation``; no lens profile needed), else any recording
    ``src.data.recording.open_recording`` reads (its IMU rotated by its ``T_cam_imu``).

    Raises:
        UserError: an unreadable log or a recording without an IMU (naming the file).
    """
    path = Path(path).expanduser()
    if path.suffix.lower() == ".gcsv":
        if not path.is_file():
            raise UserError(f"motion.gyro_log={path}: file not found")
        telemetry: tuple[Path, bool] | None = (path, True)
    else:
        target, fmt = find_input(path)
        logs = {"video": (target, False), "gcsv": (find_gyro_log(target), True)}
        telemetry = logs.get(fmt)
    if telemetry is not None:
        tel = read_telemetry(telemetry[0])
        R, _ = camera_orientation(tel, telemetry[1], None)
        return GyroLog(tel.ns, tel.gyro @ R.T, str(tel.path))
    rec = open_recording(path, require_row_delay=False)
    try:
        if rec.imu is None or rec.camera.T_cam_imu is None:
            raise UserError(
                f"motion.gyro_log={path}: the recording has no gyroscope in the camera frame"
            )
        R = np.asarray(rec.camera.T_cam_imu, dtype=np.float64)[:3, :3]
        return GyroLog(rec.imu.ns, rec.imu.gyro @ R.T, str(rec.imu.source))
    finally:
        rec.close()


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
    replay_log = (settings.get("motion") or {}).get("gyro_log")
    if replay_log is not None and settings.get("photos") is None:
        settings["photos"] = str(Path(cfg.paths.root_dir) / REPLAY_PHOTOS)
    sim_cfg = SimConfig.from_mapping(settings)
    replay = read_gyro_log(sim_cfg.gyro_log) if sim_cfg.gyro_log is not None else None
    log.info(
        f"Recording seqs {list(sim_cfg.seqs)} ({sim_cfg.frames} frames, preset {sim_cfg.preset}, "
        f"{sim_cfg.raw_resolution[0]}x{sim_cfg.raw_resolution[1]}, {sim_cfg.format}) "
        f"into {sim_cfg.out_dir}"
    )
    if replay is not None:
        log.info(f"Replaying the gyroscope of {replay.source} ({len(replay.ns)} samples)")
    dirs = record(sim_cfg, replay=replay)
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
