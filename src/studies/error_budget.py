"""Where gyro integration's error comes from: its error budget on simulated test sequences.

Gyro integration (the reference of the simulated Table 2, :func:`src.geometry.imu.gyro_flow`)
differs from the ground-truth RS -> GS1 flow for four reasons that a simulator can separate: it
ignores the translation during the readout, the gyroscope has white noise and a bias, the IMU is
sampled at 200 Hz and interpolated to the row times, and the processed ground truth itself comes
from motion capture (a smoothing spline through noisy mocap poses,
:mod:`src.data.row_poses`) rather than from the true motion. Each row of the budget
replaces one of these by the truth:

=================================  ================================================================
row                                the row poses projected
=================================  ================================================================
``true_rotation``                  the processed ground truth's rotation, translation zeroed
``true_poses``                     the processed ground truth (rotation + translation): the oracle
``gyro_noise_free``                the noise-free gyro (the true body rate at the IMU samples,
                                   interpolated to the rows as the processing does), integrated
``gyro_debiased``                  the recorded gyro minus the true bias, integrated
``gyro_recorded``                  the recorded gyro, integrated (Table 2's gyro integration)
``gyro_exact_rows``                the true body rate at every row's own time, integrated (no IMU
                                   sampling; what is left is the trapezoidal rule)
``gyro_true_translation``          the recorded gyro's rotation with the ground truth's translation
``sim_rotation``                   the simulator's exact rotation, no translation
``sim_poses``                      the simulator's exact rotation and translation
=================================  ================================================================

Every row is scored like Table 2: EPE per image against the processed ground-truth flow, the
mean over a sequence's images (``RsCorrectionMetrics``); with the ground-truth depth (the pixels
where depth and flow are known) and with RsDepthNet's depth (every pixel with a known flow, as
the oracle of ``src.models.depth_module``). A rotation alone is depth-independent; its two
columns differ only by those pixel sets. Pixels whose projection is not finite (a predicted depth
of zero) are left out, as ``src.eval`` leaves them out.

The simulator's truth comes from ``dataset-seqN/sim/`` (``src.sim.SimTruth``) of the raw
recording the processed sequence was made from, moved into the rectified cam1 frame and onto the
processed row times with the processing's own helpers (``src.data.prepare``). A recording with IMU
calibration errors (time offset, scale, misalignment) is refused: the budget's noise-free gyro
would then be ambiguous.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from src.data.processed import ProcessedSequence
from src.data.rectify import build_rectification
from src.data.row_imu import cam1rect_from_imu, imu_from_cam1rect, row_imu
from src.data.row_poses import row_times_s
from src.data.tumrs import read_sequence
from src.geometry import matrix_to_pose6, rs_to_gs_flow, se3_compose, se3_inverse
from src.geometry.imu import gyro_row_rotations
from src.models.metrics import RsCorrectionMetrics
from src.sim import SimTruth
from src.sim.config import IMU_CALIBRATION_ERRORS
from src.utils.errors import UserError

__all__ = [
    "BUDGET_ROWS",
    "BudgetError",
    "SimSignals",
    "budget_poses",
    "score_budget",
    "sim_signals",
]


class BudgetError(UserError):
    """The error budget cannot be computed; the message names the folder and why."""


# (key, label) in table order
BUDGET_ROWS: tuple[tuple[str, str], ...] = (
    ("true_rotation", "true rotation, no translation"),
    ("true_poses", "true rotation + true translation (oracle poses)"),
    ("gyro_noise_free", "gyro integration, noise-free gyro"),
    ("gyro_debiased", "gyro integration, recorded gyro minus its true bias"),
    ("gyro_recorded", "gyro integration, recorded gyro (Table 2's)"),
    ("gyro_exact_rows", "gyro integration, true rate at every row's time"),
    ("gyro_true_translation", "recorded gyro's rotation + true translation"),
    ("sim_rotation", "simulator's exact rotation, no translation"),
    ("sim_poses", "simulator's exact rotation + translation"),
)


@dataclass(frozen=True)
class SimSignals:
    """Per processed frame of one sequence, from the simulator's truth (float64 numpy).

    Attributes:
        gyro_noise_free, gyro_debiased, gyro_exact_rows: ``(n, H, 3)`` row gyroscopes (rad/s,
            rectified cam1 frame): the noise-free gyro, the recorded one minus the true bias,
            the true rate at the row times.
        sim_poses: ``(n, H, 6)`` the simulator's exact row poses (same convention as the
            processed ``pose_cam1_v1.npy``).
    """

    gyro_noise_free: np.ndarray
    gyro_debiased: np.ndarray
    gyro_exact_rows: np.ndarray
    sim_poses: np.ndarray


def sim_signals(seq: ProcessedSequence, raw_seq_dir: str | Path) -> SimSignals:
    """The simulator's signals of every frame of ``seq`` (see :class:`SimSignals`).

    Raises:
        BudgetError: no simulator truth, no processing settings, or IMU calibration errors.
    """
    raw_seq_dir = Path(raw_seq_dir)
    if not (raw_seq_dir / "sim" / "meta.json").is_file():
        raise BudgetError(
            f"{raw_seq_dir}: no simulator truth (sim/meta.json); the error budget needs a "
            "simulated recording (python -m src.simulate)"
        )
    truth = SimTruth.load(raw_seq_dir)
    imu_settings = (truth.meta.get("settings") or {}).get("imu") or {}
    errors = sorted(k for k in IMU_CALIBRATION_ERRORS if k in imu_settings)
    if errors:
        raise BudgetError(
            f"{raw_seq_dir}: recorded with IMU calibration errors {errors}; the error budget is "
            "defined for a calibrated IMU"
        )
    meta_path = seq.cam_dir / "prepare_meta.json"
    if not meta_path.is_file():
        raise BudgetError(f"{meta_path}: missing (the processing settings are needed)")
    opts = json.loads(meta_path.read_text()).get("options") or {}
    raw = read_sequence(raw_seq_dir)
    rect = build_rectification(
        raw.calib,
        (seq.width, seq.height),
        float(opts.get("balance", 0.0)),
        float(opts.get("fov_scale", 1.0)),
    )
    r_ci = cam1rect_from_imu(rect, raw.calib)
    frames = np.asarray(seq.pose_w_cam1[:, 0], dtype=np.int64)
    ref = int(raw.frame_ns[0])
    times = row_times_s(raw.frame_ns[frames], seq.height, seq.row_delay_s, ref)  # (n, H)
    imu_s = (raw.imu_ns - ref) * 1e-9
    bias, _ = truth.bias(raw.imu_ns)

    def rows(gyro: np.ndarray) -> np.ndarray:
        return row_imu(imu_s, gyro, raw.acc, r_ci, times)[..., :3]

    absolute = times.reshape(-1) + ref * 1e-9  # float seconds on the recording's clock
    exact_rate = truth.angular_velocity(absolute) @ r_ci.T
    t_world_imu = torch.from_numpy(truth.T_world_imu(absolute).reshape(*times.shape, 4, 4))
    t_world_cam = se3_compose(t_world_imu, torch.from_numpy(imu_from_cam1rect(rect, raw.calib)))
    rel = se3_compose(se3_inverse(t_world_cam[:, :1]), t_world_cam)
    return SimSignals(
        gyro_noise_free=rows(truth.angular_velocity(raw.imu_ns)),
        gyro_debiased=rows(raw.gyro - bias),
        gyro_exact_rows=exact_rate.reshape(*times.shape, 3),
        sim_poses=matrix_to_pose6(rel).numpy(),
    )


def budget_poses(
    batch: Mapping[str, torch.Tensor], signals: Mapping[int, SimSignals]
) -> dict[str, torch.Tensor]:
    """The row poses ``(B, H, 6)`` (metres, radians) of every budget row for one batch.

    Args:
        batch: a test batch of the processed data module (``row_poses``, ``gyro``, ``row_delay_s``,
            ``seq_id``, ``frame``).
        signals: :func:`sim_signals` of each sequence id of the batch.
    """
    gt = batch["row_poses"].double()
    dt = batch["row_delay_s"].double()
    seq_ids, frames = batch["seq_id"].tolist(), batch["frame"].tolist()

    def stack(name: str) -> torch.Tensor:
        arrays = [getattr(signals[s], name)[f] for s, f in zip(seq_ids, frames, strict=True)]
        return torch.from_numpy(np.stack(arrays))

    def rotation_only(rot: torch.Tensor) -> torch.Tensor:
        return torch.cat([torch.zeros_like(rot), rot], dim=-1)

    recorded = gyro_row_rotations(batch["gyro"].double(), dt)
    sim = stack("sim_poses")
    return {
        "true_rotation": rotation_only(gt[..., 3:]),
        "true_poses": gt,
        "gyro_noise_free": rotation_only(gyro_row_rotations(stack("gyro_noise_free"), dt)),
        "gyro_debiased": rotation_only(gyro_row_rotations(stack("gyro_debiased"), dt)),
        "gyro_recorded": rotation_only(recorded),
        "gyro_exact_rows": rotation_only(gyro_row_rotations(stack("gyro_exact_rows"), dt)),
        "gyro_true_translation": torch.cat([gt[..., :3], recorded], dim=-1),
        "sim_rotation": rotation_only(sim[..., 3:]),
        "sim_poses": sim,
    }


def score_budget(
    batches: Sequence[Mapping[str, torch.Tensor]] | Any,
    signals: Mapping[int, SimSignals],
    depth_net: torch.nn.Module | None = None,
) -> dict[str, dict[str, dict]]:
    """Score every budget row over test batches.

    Args:
        batches: iterable of test batches (``depth``, ``depth_mask``, ``flow``, ``flow_mask``,
            ``intrinsics``, ``lut``, ``image`` and the keys of :func:`budget_poses`).
        signals: :func:`sim_signals` per sequence id.
        depth_net: RsDepthNet (``image (B, 1, H, W) -> depth (B, H, W)``) for the second
            column, or None.

    Returns:
        ``{"true_depth": {row: RsCorrectionMetrics.compute()}, "rsdepthnet": {...}}`` (the
        second only with a depth network), plus the row ``"input"``.
    """
    names = ["input", *(k for k, _ in BUDGET_ROWS)]
    cols = ["true_depth", *(["rsdepthnet"] if depth_net is not None else [])]
    metrics = {c: {n: RsCorrectionMetrics() for n in names} for c in cols}
    with torch.inference_mode():
        for batch in batches:
            poses = budget_poses(batch, signals)
            k = batch["intrinsics"].double()
            lut = batch["lut"]
            gt_flow = batch["flow"].double()
            mask_gt = batch["flow_mask"] & batch["depth_mask"]
            depths = {
                "true_depth": (
                    torch.where(batch["depth_mask"], batch["depth"], 1.0).double(),
                    mask_gt,
                )
            }
            if depth_net is not None:
                depths["rsdepthnet"] = (depth_net(batch["image"]).double(), batch["flow_mask"])
            for col, (depth, mask) in depths.items():
                m = metrics[col]
                m["input"].update(torch.zeros_like(gt_flow), gt_flow, mask, batch["seq_id"])
                for name, pose in poses.items():
                    flow = rs_to_gs_flow(depth, pose, k, lut)
                    # a pixel without a finite prediction (a zero depth) is left out, as src.eval
                    ok = mask & torch.isfinite(flow).all(-1)
                    m[name].update(flow, gt_flow, ok, batch["seq_id"])
    return {c: {n: m.compute() for n, m in metrics[c].items()} for c in cols}
