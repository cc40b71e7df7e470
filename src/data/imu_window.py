"""The IMU around each processed frame: a window of samples on a uniform grid, in the cam1 frame.

The processed layout holds the IMU at each image row only (``imu_cam1_v1.npy``: the readout, 30
ms). A model that estimates the camera's velocity from the accelerometer needs more of the stream
(``src.models.components.imu_window_posenet``); this module cuts it from the raw recording the
processed sequence was made from, with the processing's own steps, so that the window and the
processed row IMU are the same signal:

- the IMU samples are rotated into the rectified cam1 frame and interpolated linearly to the
  requested times (:func:`src.data.row_imu.row_imu`, the step that made the row IMU, with
  the rectification rebuilt from the processed folder's settings,
  :func:`src.data.rectify.build_rectification`);
- times are seconds relative to the frame's first row (the processed row 0): window sample ``k``
  is at ``offsets[k]`` (:func:`window_offsets`: ``-past_s .. +future_s`` at ``rate_hz``, 0
  included), the clock of the recording's IMU after its ``timeshift_cam_imu``.

A window sample outside the recorded IMU is marked invalid (channel 6 = 0) and holds the nearest
recorded value. The offset-0 sample must equal the processed row 0's IMU: a raw folder that is not
the recording the sequence came from is refused with a :class:`ImuWindowError` naming both.

Array layout (float32): ``(n, K, 7)`` = per processed frame, per window sample: ``gx, gy, gz``
(rad/s), ``ax, ay, az`` (m/s^2, specific force; at the camera centre with ``lever_arm: true``,
:func:`window_samples`) and ``valid`` (1 / 0).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from src.data.processed import ProcessedSequence
from src.data.rectify import build_rectification
from src.data.row_imu import cam1rect_from_imu, row_imu
from src.data.tumrs import find_sequences, read_sequence
from src.utils.errors import UserError

__all__ = [
    "WINDOW_CHANNELS",
    "ImuWindowError",
    "camera_lever_arm",
    "check_window_options",
    "imu_windows",
    "sequence_imu_windows",
    "window_offsets",
    "window_samples",
]

WINDOW_CHANNELS = ("gx", "gy", "gz", "ax", "ay", "az", "valid")
_OPTIONS = ("past_s", "future_s", "rate_hz", "raw_dir", "lever_arm")
# the offset-0 sample against the processed row 0 (both float64 interpolations of one signal)
_MATCH_TOL = 1e-5


class ImuWindowError(UserError):
    """The IMU window cannot be cut; the message names the folder and what is wrong."""


def window_offsets(past_s: float, future_s: float, rate_hz: float) -> np.ndarray:
    """``(K,)`` seconds relative to the frame's first row: ``k / rate_hz`` for ``k`` from
    ``-round(past_s * rate_hz)`` to ``round(future_s * rate_hz)`` (0 is always a sample)."""
    for name, value in (("past_s", past_s), ("future_s", future_s)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise ImuWindowError(f"imu_window.{name} must be seconds >= 0, got {value!r}")
    if not (isinstance(rate_hz, int | float) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ImuWindowError(f"imu_window.rate_hz must be > 0, got {rate_hz!r}")
    lo, hi = round(past_s * rate_hz), round(future_s * rate_hz)
    return np.arange(-lo, hi + 1, dtype=np.float64) / float(rate_hz)


def check_window_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """The ``data.imu_window`` block as a plain dict (defaults filled in), or an error naming the
    unknown key."""
    opts = dict(options)
    unknown = sorted(set(opts) - set(_OPTIONS))
    if unknown:
        raise ImuWindowError(f"data.imu_window: unknown key(s) {unknown}; known: {list(_OPTIONS)}")
    out = {"past_s": 0.5, "future_s": 0.5, "rate_hz": 200.0, "raw_dir": None, "lever_arm": False,
           **opts}  # fmt: skip
    if not isinstance(out["lever_arm"], bool):
        raise ImuWindowError(f"data.imu_window.lever_arm: true or false, got {out['lever_arm']!r}")
    window_offsets(out["past_s"], out["future_s"], out["rate_hz"])  # checks the numbers
    return out


def window_samples(
    imu_s: np.ndarray,
    gyro: np.ndarray,
    acc: np.ndarray,
    R_cam_imu: np.ndarray,
    start_s: np.ndarray,
    offsets: np.ndarray,
    lever_arm: np.ndarray | None = None,
) -> np.ndarray:
    """The IMU window of each frame: the one construction of training (:func:`sequence_imu_windows`)
    and serving (``src.correct``, ``src.inference.stream``).

    Args:
        imu_s: ``(M,)`` increasing IMU sample times (seconds, the clock of ``start_s``).
        gyro, acc: ``(M, 3)`` rad/s and m/s^2 in the IMU frame.
        R_cam_imu: ``(3, 3)`` rotates IMU-frame vectors into the camera frame of the rows.
        start_s: ``(n,)`` time of each frame's first row (the row the poses are relative to).
        offsets: ``(K,)`` seconds relative to it (:func:`window_offsets`).
        lever_arm: ``(3,)`` the camera centre's position relative to the IMU in the camera frame
            (m; :func:`camera_lever_arm`), or None. Given, the specific force is moved to the
            camera centre, ``a + alpha x r + omega x (omega x r)`` (the rigid body's
            acceleration at ``r``; ``alpha`` the window gyroscope's derivative), so that the
            dead-reckoned velocity is the camera's and not the IMU's.

    Returns:
        ``(n, K, 7)`` float64: the IMU interpolated linearly at ``start_s + offsets`` and rotated
        (:func:`src.data.row_imu.row_imu`), ``valid`` = 1 where the time lies inside the
        samples (else 0, the nearest sample's value held).
    """
    offsets = np.asarray(offsets, np.float64)
    times = np.asarray(start_s, dtype=np.float64)[:, None] + offsets[None]
    inside = (times >= imu_s[0]) & (times <= imu_s[-1])
    values = row_imu(imu_s, gyro, acc, R_cam_imu, np.clip(times, imu_s[0], imu_s[-1]))
    if lever_arm is not None and len(offsets) > 1:
        r = np.broadcast_to(np.asarray(lever_arm, dtype=np.float64), values[..., :3].shape)
        omega = values[..., :3]
        alpha = np.gradient(omega, offsets, axis=1)
        values[..., 3:6] += np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))
    return np.concatenate([values, inside[..., None].astype(np.float64)], axis=-1)


def camera_lever_arm(T_cam_imu: np.ndarray, R_out_cam: np.ndarray | None = None) -> np.ndarray:
    """``(3,)`` the camera centre relative to the IMU (m) in the camera frame, ``-t`` of
    ``T_cam_imu`` (``p_cam = R p_imu + t``: the IMU's origin lies at ``t`` in the camera frame),
    rotated by ``R_out_cam`` into another camera frame (the rectified one) when given."""
    r = -np.asarray(T_cam_imu, dtype=np.float64)[:3, 3]
    return r if R_out_cam is None else np.asarray(R_out_cam, dtype=np.float64) @ r


def _prepare_settings(seq: ProcessedSequence) -> dict[str, Any]:
    path = seq.cam_dir / "prepare_meta.json"
    if not path.is_file():
        raise ImuWindowError(
            f"{path}: missing; the IMU window needs the processing settings and the raw recording "
            "the sequence was made from (a folder made by python -m src.prepare)"
        )
    return json.loads(path.read_text())


def sequence_imu_windows(
    seq: ProcessedSequence, raw_seq_dir: str | Path, offsets: np.ndarray, lever_arm: bool = False
) -> np.ndarray:
    """The IMU window of every frame of ``seq``, cut from its raw recording ``raw_seq_dir``.

    Args:
        seq: the processed sequence.
        raw_seq_dir: the raw ``dataset-seqN`` folder it was processed from.
        offsets: ``(K,)`` seconds relative to each frame's first row (:func:`window_offsets`).
        lever_arm: move the specific force to the rectified cam1's centre (the rig's
            ``T_cam_imu``; :func:`window_samples`).

    Returns:
        ``(n, K, 7)`` float32 (module docstring).

    Raises:
        ImuWindowError: the raw folder is not the sequence's recording (frame count, time range
            or the IMU at row 0 differ), or the folder has no processing settings.
    """
    meta = _prepare_settings(seq)
    raw = read_sequence(raw_seq_dir)
    rec = meta.get("raw") or {}
    if (len(raw.frame_ns), int(raw.frame_ns[0]), int(raw.frame_ns[-1])) != (
        rec.get("frames"),
        rec.get("first_ns"),
        rec.get("last_ns"),
    ):
        raise ImuWindowError(
            f"{raw_seq_dir}: not the recording {seq.root} was processed from (its "
            f"prepare_meta.json names {rec.get('frames')} frames from {rec.get('first_ns')} to "
            f"{rec.get('last_ns')} ns; the folder holds {len(raw.frame_ns)} from "
            f"{int(raw.frame_ns[0])} to {int(raw.frame_ns[-1])})"
        )
    opts = meta.get("options") or {}
    rect = build_rectification(
        raw.calib,
        (seq.width, seq.height),
        float(opts.get("balance", 0.0)),
        float(opts.get("fov_scale", 1.0)),
    )
    frames = np.asarray(seq.pose_w_cam1[:, 0], dtype=np.int64)
    ref = int(raw.frame_ns[0])
    imu_s = (raw.imu_ns - ref) * 1e-9  # as the processing times its rows (prepare/pipeline.py)
    start = (raw.frame_ns[frames] - ref) * 1e-9
    lever = camera_lever_arm(raw.calib.cam1.T_cam_imu, rect.R_rect_cam1) if lever_arm else None
    out = window_samples(
        imu_s, raw.gyro, raw.acc, cam1rect_from_imu(rect, raw.calib), start, offsets, lever
    )
    zero = int(np.argmin(np.abs(offsets)))
    if abs(float(offsets[zero])) < 1e-12:
        c = 6 if lever is None else 3  # (the specific force moved to the camera: not the row's)
        diff = float(np.max(np.abs(out[:, zero, :c] - seq.row_imu[:, 0, :c])))
        if not diff <= _MATCH_TOL:
            raise ImuWindowError(
                f"{raw_seq_dir}: its IMU at the frames' first rows differs from {seq.root}'s row "
                f"IMU by up to {diff:.3g} (not the recording it was processed from?)"
            )
    return out.astype(np.float32)


def imu_windows(
    sequences: Mapping[int, ProcessedSequence], raw_dir: str | Path, options: Mapping[str, Any]
) -> dict[int, np.ndarray]:
    """:func:`sequence_imu_windows` of every sequence, the raw folders found as
    ``raw_dir/dataset-seqN`` (``options``: ``past_s``, ``future_s``, ``rate_hz``)."""
    opts = check_window_options(options)
    offsets = window_offsets(opts["past_s"], opts["future_s"], opts["rate_hz"])
    found = find_sequences(raw_dir)
    missing = sorted(set(sequences) - set(found))
    if missing:
        raise ImuWindowError(
            f"{raw_dir}: no raw recording of sequence(s) {missing} (dataset-seqN folders found: "
            f"{sorted(found)}); data.imu_window.raw_dir names the raw folder"
        )
    return {
        s: sequence_imu_windows(q, found[s], offsets, bool(opts["lever_arm"]))
        for s, q in sequences.items()
    }
