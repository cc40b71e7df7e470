"""Correct every frame of a recording that has no ground truth (``python -m src.correct``).

Per frame: read the raw RS image, resample it to the output pinhole camera
(``src.data.undistort``), give every output row its capture time, then

- ``gyro``: integrate the gyroscope (rotated into the camera, camera-IMU time shift applied) from
  the reference row over the row times (``src.geometry.imu.gyro_row_rotations``) and
  warp with the rotation-only flow (``src.geometry.rotation_only_flow``): no network, no depth;
- ``network`` / ``smarsc``: RsDepthNet's depth and RsPoseNet's (or VelocityNet's) row poses, fed
  with the recording's own IMU at the row times, projected to the reference row
  (``src.geometry.rs_to_gs_flow``);

and turn the forward flow into the corrected image (``src.correction.correct_image``). The
corrected image is what a global-shutter camera at the reference row's pose would see
(``ref_row``: ``first`` row 0, the networks' training convention, or ``middle``, row
``(H - 1) // 2``), stamped with that row's capture time on the camera's clock.

Frames stream through in batches (reading and writing in worker threads), so memory is bounded by
a few batches. Every PNG is written under a temporary name and renamed; a rerun skips the frames
already written (and refuses an ``out_dir`` written with other settings). A frame whose readout
the IMU does not cover is skipped with its reason. The correction never reads the simulator's
truth (``score=true`` reads it afterwards, ``src.inference.score``).
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections import Counter
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from src.correction import correct_image
from src.data.prepare.images import ImageReadError, read_gray
from src.data.prepare.row_imu import row_imu
from src.data.prepare.row_poses import coverage_drops
from src.data.undistort import Undistortion, first_row_offset_s
from src.formats.recording import STAMP_ROWS, Recording
from src.formats.sensor import row_time_s
from src.geometry import pose6_compose, pose6_inverse, rotation_only_flow, rs_to_gs_flow
from src.geometry.imu import gyro_row_rotations
from src.inference.backends import Network
from src.utils.errors import UserError
from src.utils.io import remove_stray_temps, save_json_atomic, save_png_atomic

log = logging.getLogger(__name__)

__all__ = [
    "METHODS",
    "REF_ROWS",
    "STAGES",
    "CorrectError",
    "CorrectOptions",
    "FrameResult",
    "correct_recording",
    "frame_plan",
]

METHODS = ("gyro", "network", "smarsc")
REF_ROWS = ("first", "middle")
STAGES = ("read", "undistort", "imu", "depth_net", "pose_net", "projection", "correction", "write")
# the video and score callbacks are timed apart from the correction stages
EXTRA_STAGES = ("callbacks",)
SETTINGS_FILE = "settings.json"


class CorrectError(UserError):
    """The correction cannot run as configured; the message names the setting or file."""


@dataclass(frozen=True)
class CorrectOptions:
    """Settings of one correction run (conf/correct.yaml).

    Attributes:
        method: one of :data:`METHODS`.
        stamp_row: the frame stamps' row (``src.formats.recording.STAMP_ROWS``); None = the
            layout's default.
        ref_row: one of :data:`REF_ROWS` (``first``: the first-read row, row 0 of a
            top-to-bottom readout, row ``H - 1`` of a bottom-to-top one).
        batch_size: frames per batch.
        iters: fixed-point iterations of the flow inversion.
        max_imu_gap_s: a frame whose readout overlaps a longer gap between IMU samples is
            skipped.
        device: torch device of the geometry and correction (and torch networks).
        exposure_ms: exposure of every frame for ``stamp_row=exposure_start`` when the recording
            lists none.
        max_frames: correct only the first ``max_frames`` frames (None = all).
        progress: show a progress bar.
    """

    method: str = "gyro"
    stamp_row: str | None = None
    ref_row: str = "first"
    batch_size: int = 4
    iters: int = 4
    max_imu_gap_s: float = 0.05
    device: str = "cpu"
    exposure_ms: float | None = None
    max_frames: int | None = None
    progress: bool = True

    def validate(self) -> None:
        if self.method not in METHODS:
            raise CorrectError(f"method must be one of {list(METHODS)}, got {self.method!r}")
        if self.stamp_row is not None and self.stamp_row not in STAMP_ROWS:
            raise CorrectError(
                f"stamp_row must be one of {list(STAMP_ROWS)}, got {self.stamp_row!r}"
            )
        if self.ref_row not in REF_ROWS:
            raise CorrectError(f"ref_row must be one of {list(REF_ROWS)}, got {self.ref_row!r}")
        if int(self.batch_size) < 1 or int(self.iters) < 1:
            raise CorrectError("batch_size and iters must be >= 1")


@dataclass
class FrameResult:
    """One corrected frame, handed to the ``on_frame`` callbacks (video, score).

    Attributes:
        index: frame index in the recording. stamp_ns: its stamp. out_ns: the corrected frame's
        stamp (reference-row time). rs: ``(H, W)`` uint8 input in the output camera.
        corrected: ``(H, W)`` uint8. flow: ``(H, W, 2)`` float32 forward RS -> GS flow.
        row0_s: capture time of raw row 0, seconds since ``ref_ns`` of the plan (the last row
        read by a bottom-to-top camera).
        written: written in this run (False: found on disk).
    """

    index: int
    stamp_ns: int
    out_ns: int
    rs: np.ndarray
    corrected: np.ndarray
    flow: np.ndarray
    row0_s: float
    written: bool


@dataclass
class FramePlan:
    """Times of the frames to correct (see :func:`frame_plan`)."""

    ref_ns: int
    stamp_row: str
    ref_index: int
    row0_s: np.ndarray
    out_ns: np.ndarray
    keep: np.ndarray
    skipped: list[dict[str, Any]] = field(default_factory=list)


def frame_plan(
    rec: Recording, undist: Undistortion, opts: CorrectOptions, needs_imu: bool
) -> FramePlan:
    """Capture time of raw row 0 of every frame, the corrected frames' stamps, and the frames
    to skip (IMU does not cover the readout) with their reasons. A bottom-to-top camera
    (``RsCamera.readout_direction``) reads its last row first: ``ref_row=first`` is then that
    row (``src.formats.sensor.row_time_s``)."""
    cam = rec.camera
    stamp_row = opts.stamp_row or rec.stamp_row
    n = len(rec) if opts.max_frames is None else min(len(rec), int(opts.max_frames))
    ref_ns = int(rec.frame_ns[0])
    h_raw = cam.resolution[1]
    expo = rec.exposure_ms
    offsets = np.array(
        [
            first_row_offset_s(
                stamp_row,
                cam.row_delay_s,
                h_raw,
                (expo[i] if expo is not None else opts.exposure_ms),
            )
            for i in range(n)
        ]
    )
    stamps = (rec.frame_ns[:n] - ref_ns).astype(np.float64) * 1e-9
    first = stamps + offsets  # the first-read row
    h = undist.size[1]
    direction = cam.readout_direction
    row0 = row_time_s(first, 0, undist.row_dt, direction, h)
    if direction == "top_to_bottom":
        ref_index = 0 if opts.ref_row == "first" else (h - 1) // 2
    else:
        ref_index = h - 1 if opts.ref_row == "first" else (h - 1) // 2
    ref_s = row_time_s(offsets, ref_index, undist.row_dt, direction, h)
    out_ns = rec.frame_ns[:n] + np.rint(ref_s * 1e9).astype(np.int64)
    reasons: list[str | None] = [None] * n
    if needs_imu:
        imu_s = (rec.imu.ns - ref_ns).astype(np.float64) * 1e-9 - cam.timeshift_cam_imu_s
        end = first + (h - 1) * undist.row_dt
        reasons = coverage_drops(first, end, imu_s, opts.max_imu_gap_s, "IMU")
    keep = np.array([r is None for r in reasons], dtype=bool)
    skipped = [{"stamp_ns": int(rec.frame_ns[i]), "reason": r} for i, r in enumerate(reasons) if r]
    return FramePlan(ref_ns, stamp_row, ref_index, row0, out_ns, keep, skipped)


class _Timer:
    """Seconds and frames per stage (CUDA synchronised), thread-safe enough for one writer per
    stage."""

    def __init__(self, device: torch.device) -> None:
        self.device = device
        self.seconds: Counter[str] = Counter()
        self.frames: Counter[str] = Counter()

    @contextmanager
    def __call__(self, stage: str, frames: int) -> Iterator[None]:
        sync = self.device.type == "cuda" and stage in ("depth_net", "pose_net", "projection",
                                                          "correction", "imu")  # fmt: skip
        if sync:
            torch.cuda.synchronize(self.device)
        t0 = time.perf_counter()
        yield
        if sync:
            torch.cuda.synchronize(self.device)
        self.seconds[stage] += time.perf_counter() - t0
        self.frames[stage] += frames

    def fps(self) -> dict[str, float]:
        return {
            s: self.frames[s] / self.seconds[s] if self.seconds[s] > 0 else math.nan
            for s in (*STAGES, *EXTRA_STAGES)
            if s in self.seconds
        }


def _settings(
    rec: Recording,
    undist: Undistortion,
    opts: CorrectOptions,
    plan: FramePlan,
    pose: Network | None,
    depth: Network | None,
) -> dict[str, Any]:
    """What decides the output frames (a rerun into the same out_dir must match)."""
    cam = rec.camera
    nets = {
        k: None if n is None else {"file": str(n.path.resolve()), "backend": n.backend}
        for k, n in (("pose", pose), ("depth", depth))
    }
    return {
        "input": str(rec.root.resolve()),
        "method": opts.method,
        "networks": nets,
        "size": list(undist.size),
        "intrinsics": [float(x) for x in undist.intrinsics],
        "stamp_row": plan.stamp_row,
        "ref_row": opts.ref_row,
        "row_delay_s": cam.row_delay_s,
        "timeshift_cam_imu_s": cam.timeshift_cam_imu_s,
        "iters": int(opts.iters),
        "max_imu_gap_s": float(opts.max_imu_gap_s),
        # (only when not the default, so folders written before the key existed still match)
        **(
            {"readout_direction": cam.readout_direction}
            if cam.readout_direction != "top_to_bottom"
            else {}
        ),
    }


def _check_settings(out: Path, settings: dict[str, Any]) -> None:
    path = out / SETTINGS_FILE
    if path.is_file():
        old = json.loads(path.read_text(encoding="utf-8"))
        new = json.loads(json.dumps(settings))
        if old != new:
            diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
            raise CorrectError(
                f"{out} holds frames corrected with other settings (differs in {diff}, see "
                f"{path}); use another out_dir or delete it"
            )
    else:
        save_json_atomic(path, settings, indent=1, sort_keys=True)


def correct_recording(
    rec: Recording,
    out_dir: str | Path,
    undist: Undistortion,
    opts: CorrectOptions,
    pose: Network | None = None,
    depth: Network | None = None,
    on_frame: list[Callable[[FrameResult], None]] | None = None,
    need_all: bool = False,
) -> dict[str, Any]:
    """Correct the frames of ``rec`` into ``out_dir/frames/<out_ns>.png``.

    Args:
        rec: the recording.
        out_dir: output folder (``frames/`` and ``settings.json`` are written here).
        undist: the resampling to the output camera (the networks' input camera for
            ``network`` / ``smarsc``).
        opts: the options.
        pose, depth: the networks of ``network`` / ``smarsc``.
        on_frame: called with every corrected frame in order (frames found on disk included).
        need_all: process the frames found on disk too (their PNG is not rewritten), for
            callbacks that need each frame's flow.

    Returns:
        The run's part of ``summary.json``: frame counts, skipped frames with their reasons,
        frames/s and seconds per stage, the corrected frames' stamps (``out_ns`` of the frames
        on disk, in order).
    """
    opts.validate()
    dev = torch.device(opts.device)
    uses_nets = opts.method in ("network", "smarsc")
    if uses_nets and (pose is None or depth is None):
        raise CorrectError(f"method={opts.method} needs pose_ckpt=... and depth_ckpt=...")
    needs_imu = opts.method == "gyro" or (uses_nets and (pose.sensors != "none" or pose.gyro_prior))
    if needs_imu and rec.imu is None:
        what = "method=gyro" if opts.method == "gyro" else (
            f"pose_ckpt={pose.path} (sensors={pose.sensors!r})"
        )  # fmt: skip
        raise CorrectError(f"{rec.root}: {what} needs IMU samples, and the recording has none")
    btt = rec.camera.readout_direction == "bottom_to_top"
    if uses_nets and btt:
        raise CorrectError(
            f"{rec.camera.source}: the camera reads bottom-to-top; method={opts.method}'s "
            "networks were trained on top-to-bottom readouts (method=gyro honours either)"
        )
    if needs_imu and rec.camera.T_cam_imu is None:
        raise CorrectError(
            f"{rec.camera.source}: no T_cam_imu (camera-IMU extrinsics); the IMU cannot be "
            "rotated into the camera (a Kalibr camchain-imucam.yaml has it)"
        )
    out = Path(out_dir)
    frames_dir = out / "frames"
    frames_dir.mkdir(parents=True, exist_ok=True)
    remove_stray_temps(out)
    plan = frame_plan(rec, undist, opts, needs_imu)
    _check_settings(out, _settings(rec, undist, opts, plan, pose, depth))

    h = undist.size[1]
    k = torch.tensor(undist.intrinsics, dtype=torch.float32, device=dev)[None]
    lut = torch.from_numpy(undist.lut).to(dev)
    dt = float(undist.row_dt)
    # each output row's capture time after raw row 0's (negative bottom-to-top)
    rows = row_time_s(0.0, np.arange(h, dtype=np.float64), dt, rec.camera.readout_direction, h)
    rows = rows - rows[0]
    imu_samples = None
    if needs_imu:
        cam = rec.camera
        R = np.asarray(cam.T_cam_imu, dtype=np.float64)[:3, :3]
        imu_s = (rec.imu.ns - plan.ref_ns).astype(np.float64) * 1e-9 - cam.timeshift_cam_imu_s
        # rotated into the camera once (row_imu then applies the identity)
        imu_samples = (imu_s, rec.imu.gyro @ R.T, rec.imu.acc @ R.T, np.eye(3))
    timer = _Timer(dev)
    callbacks = list(on_frame or [])
    todo = [i for i in np.nonzero(plan.keep)[0].tolist()]
    paths = {i: frames_dir / f"{int(plan.out_ns[i])}.png" for i in todo}
    done = {i for i in todo if paths[i].is_file()}
    work = todo if (need_all or callbacks) else [i for i in todo if i not in done]
    batches = [work[j : j + opts.batch_size] for j in range(0, len(work), opts.batch_size)]
    raw_size = tuple(rec.camera.resolution)

    def load(batch: list[int]) -> list[np.ndarray]:
        images = []
        for i in batch:
            with timer("read", 1):
                try:
                    raw = read_gray(rec.images[i], raw_size)
                except (ImageReadError, FileNotFoundError) as err:
                    raise CorrectError(str(err)) from None
            with timer("undistort", 1):
                images.append(undist.apply(raw))
        return images

    def store(i: int, image: np.ndarray) -> None:
        with timer("write", 1):
            save_png_atomic(paths[i], image)

    written = 0
    bar = tqdm(total=len(todo), initial=len(todo) - len(work), desc="correct", unit="frame",
               disable=not opts.progress)  # fmt: skip
    t_start = time.perf_counter()
    with ThreadPoolExecutor(1) as reader, ThreadPoolExecutor(1) as writer, torch.inference_mode():
        pending: list[Future] = []
        ahead = reader.submit(load, batches[0]) if batches else None
        for b, batch in enumerate(batches):
            images = ahead.result()
            ahead = reader.submit(load, batches[b + 1]) if b + 1 < len(batches) else None
            B = len(batch)
            rs = torch.from_numpy(np.stack(images)).to(dev)
            imu = None
            if imu_samples is not None:
                with timer("imu", B):
                    times = plan.row0_s[batch][:, None] + rows[None, :]
                    imu_s, gyro, acc, R = imu_samples
                    imu = torch.from_numpy(row_imu(imu_s, gyro, acc, R, times)).float().to(dev)
            row_dt = torch.full((B,), dt, device=dev)
            if opts.method == "gyro":
                with timer("projection", B):
                    g = imu[..., :3].double()
                    # integrated in capture order: bottom-to-top from the last row
                    rot = (
                        gyro_row_rotations(g.flip(1), dt).flip(1)
                        if btt
                        else gyro_row_rotations(g, dt)
                    ).float()
                    poses = torch.cat([torch.zeros_like(rot), rot], dim=-1)
                    poses = _rereference(poses, plan.ref_index)
                    flow = rotation_only_flow(poses[..., 3:].contiguous(), k.expand(B, 4), lut)
            else:
                image = rs[:, None].float() / 255.0
                with timer("depth_net", B):
                    d = depth(image).to(dev)
                with timer("pose_net", B):
                    poses = pose(image, imu, row_dt).to(dev)
                with timer("projection", B):
                    poses = _rereference(poses, plan.ref_index)
                    flow = rs_to_gs_flow(d, poses, k.expand(B, 4), lut)
            with timer("correction", B):
                corrected = correct_image(rs, flow, iters=opts.iters).cpu().numpy()
            flows = flow.float().cpu().numpy()
            rs_np = rs.cpu().numpy()
            for j, i in enumerate(batch):
                fresh = i not in done
                if fresh:
                    pending.append(writer.submit(store, i, corrected[j]))
                    written += 1
                result = FrameResult(
                    index=i,
                    stamp_ns=int(rec.frame_ns[i]),
                    out_ns=int(plan.out_ns[i]),
                    rs=rs_np[j],
                    corrected=corrected[j],
                    flow=flows[j],
                    row0_s=float(plan.row0_s[i]),
                    written=fresh,
                )
                if callbacks:
                    with timer("callbacks", 1):
                        for cb in callbacks:
                            cb(result)
            while len(pending) > 2 * opts.batch_size:
                pending.pop(0).result()
            bar.update(sum(1 for i in batch if i not in done))
        for fut in pending:
            fut.result()
    bar.close()
    wall = time.perf_counter() - t_start
    n_work = len(work)
    fps = timer.fps()
    fps["total"] = n_work / wall if wall > 0 and n_work else math.nan
    return {
        "frames_total": len(rec),
        "frames_considered": len(plan.keep),
        "frames_written": written,
        "frames_resumed": len(done),
        "frames_skipped": plan.skipped,
        "fps": fps,
        "seconds": {**{s: float(v) for s, v in timer.seconds.items()}, "wall": wall},
        "frames_processed": n_work,
        "stamp_row": plan.stamp_row,
        "out_ns": [int(plan.out_ns[i]) for i in todo],
        "row0_s": [float(plan.row0_s[i]) for i in todo],
        "ref_ns": plan.ref_ns,
        "options": asdict(opts),
    }


def _rereference(poses: torch.Tensor, ref_index: int) -> torch.Tensor:
    """Row poses relative to row 0 ``(B, R, 6)`` -> relative to row ``ref_index``:
    ``T'_v = T_ref^-1 T_v`` (the GS camera at the reference row's pose)."""
    if ref_index == 0:
        return poses
    ref = pose6_inverse(poses[:, ref_index : ref_index + 1]).expand_as(poses)
    return pose6_compose(ref.contiguous(), poses)
