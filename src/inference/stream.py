"""Correct every frame of a recording that has no ground truth (``python -m src.correct``).

Per frame: read the raw RS image, resample it to the output pinhole camera
(``src.data.undistort``), give every output row its capture time, then

- ``gyro``: integrate the gyroscope (rotated into the camera, camera-IMU time shift applied) over
  the row times and correct by inverse mapping, one remap of the raw image per frame with the
  undistortion folded in (``src.inference.gyro_remap``): no network, no depth, no forward flow
  (computed only for callbacks that score it, ``need_all``);
- ``network`` / ``smarsc``: the depth network's depth (RsDepthNet or FastDepthNet) and the pose
  network's row poses (RsPoseNet, VelocityNet or ImuWindowPoseNet), fed with the recording's own
  IMU at the row times, projected to the reference row (``src.geometry.rs_to_gs_flow``), and the
  forward flow turned into the corrected image (``src.correction.correct_image``). An
  ImuWindowPoseNet also gets the IMU around each frame: its window (``past_s`` before to
  ``future_s`` after the frame's first row at ``rate_hz``, from its checkpoint) cut from the
  recording's IMU by the function training uses (``src.data.imu_window.window_samples``), in the
  camera frame on the camera clock as the row IMU; a frame whose window the IMU does not cover is
  skipped (cause ``imu_window``). The causal variant (``future_s=0``,
  ``conf/experiment/beyond_gyro_imu_window_causal.yaml``) needs no IMU after the frame: the last
  frames of a recording, and a stream corrected as it arrives, keep theirs.

The
corrected image is what a global-shutter camera at the reference row's pose would see
(``ref_row``: ``first`` row 0, the networks' training convention, or ``middle``, row
``(H - 1) // 2``: ``src.formats.sensor.middle_row`` rounded down), stamped with that row's capture
time on the camera's clock.

Frames stream through in batches (reading in a worker thread one batch ahead, PNG writing in two
worker threads, the correction in the calling thread: decode, correct and encode overlap on the
cores), so memory is bounded by a few batches. Every PNG is written under a temporary name and
renamed; a rerun skips the frames already written, and refuses an ``out_dir`` whose frames were
made from other settings, inputs or networks (``src.inference.outdir``: the resume key). A frame
whose readout the IMU does not cover, or whose image cannot be read (:func:`read_raw_frame`), is
skipped with its reason (``on_bad_frame=stop``: the run stops there); :class:`StreamState` keeps
what the run has done, so that the caller can write its summary on every exit path. The
correction never reads the simulator's truth (``score=true`` reads it afterwards,
``src.inference.score``).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from src.correction import correct_image
from src.data.images import ImageReadError
from src.data.imu_window import camera_lever_arm, window_samples
from src.data.rectify import scale_intrinsics
from src.data.row_imu import row_imu
from src.data.row_poses import coverage_drops
from src.data.undistort import Undistortion
from src.formats.recording import Recording, first_row_offset_s
from src.formats.sensor import middle_row, readout_time_s, row_time_s
from src.geometry import pose6_compose, pose6_inverse, rs_to_gs_flow
from src.inference.backends import Network
from src.inference.gyro_remap import GyroRemap, camera_imu
from src.inference.options import METHODS, ON_BAD_FRAME, REF_ROWS, CorrectError, CorrectOptions
from src.inference.outdir import check_resume, frame_path, input_files, resume_key
from src.utils.io import remove_stray_temps, save_png_atomic

log = logging.getLogger(__name__)

__all__ = [
    "METHODS",
    "ON_BAD_FRAME",
    "REF_ROWS",
    "STAGES",
    "CorrectError",
    "CorrectOptions",
    "FrameError",
    "FrameResult",
    "StreamState",
    "check_inputs",
    "correct_recording",
    "frame_channels",
    "frame_plan",
    "read_raw_frame",
]

STAGES = ("read", "undistort", "imu", "depth_net", "pose_net", "projection", "correction", "write")
# the video and score callbacks are timed apart from the correction stages
EXTRA_STAGES = ("callbacks", "flow")
# PNG-writing threads: encoding is the dearest stage of method=gyro at full resolution (a 1920 x
# 1080 PNG costs about twice its correction), so two encode while the main thread corrects
_WRITERS = 2


class FrameError(CorrectError):
    """A frame could not be corrected and ``on_bad_frame=stop`` ends the run there."""


def frame_channels(rec: Recording) -> int:
    """3 when the recording's frames are in colour (its frame source says so: image files,
    videos), else 1; a source that reads grey only (bags) is 1."""
    return int(getattr(rec.frames, "channels", 1)) if hasattr(rec.frames, "read_colour") else 1


def read_raw_frame(rec: Recording, index: int, colour: bool = False) -> np.ndarray:
    """Frame ``index`` of ``rec`` as its raw ``(H, W)`` uint8 grey image (``colour``:
    ``(H, W, 3)`` BGR, from a source whose :func:`frame_channels` is 3): the one place the
    stream reads a frame.

    Raises:
        ImageReadError: it cannot be decoded or has another size than the calibration's
            (``ImageSizeError``). FileNotFoundError: its file is missing.
    """
    return rec.frames.read_colour(index) if colour else rec.read_frame(index)


@dataclass
class FrameResult:
    """One corrected frame, handed to the ``on_frame`` callbacks (video, score).

    Attributes:
        index: frame index in the recording. stamp_ns: its stamp. out_ns: the corrected frame's
        stamp (reference-row time). rs: ``(H, W)`` uint8 input in the output camera.
        corrected: ``(H, W)`` uint8. flow: ``(H, W, 2)`` float32 forward RS -> GS flow
        (``method=gyro``: None unless ``need_all``, the gyro path needs none).
        row0_s: capture time of raw row 0, seconds since ``ref_ns`` of the plan (the last row
        read by a bottom-to-top camera).
        written: written in this run (False: found on disk).
    """

    index: int
    stamp_ns: int
    out_ns: int
    rs: np.ndarray
    corrected: np.ndarray
    flow: np.ndarray | None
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
    rec: Recording,
    undist: Undistortion,
    opts: CorrectOptions,
    needs_imu: bool,
    window: np.ndarray | None = None,
) -> FramePlan:
    """Capture time of raw row 0 of every frame, the corrected frames' stamps, and the frames
    to skip with their reasons: the IMU does not cover the readout (cause ``imu``) or, for a
    pose network that reads the IMU around the frame (``window``: its ``(K,)`` sample offsets
    from the first row, :attr:`src.inference.backends.Network.window_offsets`), that window
    (cause ``imu_window``; gaps longer than ``max_imu_gap_s`` count as not covered). A
    bottom-to-top camera (``RsCamera.readout_direction``) reads its last row first:
    ``ref_row=first`` is then that row (``src.formats.sensor.row_time_s``)."""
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
    row0 = row_time_s(first, 0, undist.row_delay_s, direction, h)
    first_read = 0 if direction == "top_to_bottom" else h - 1
    ref_index = first_read if opts.ref_row == "first" else int(middle_row(h))
    ref_s = row_time_s(offsets, ref_index, undist.row_delay_s, direction, h)
    out_ns = rec.frame_ns[:n] + np.rint(ref_s * 1e9).astype(np.int64)
    reasons: list[str | None] = [None] * n
    if needs_imu:
        imu_s = (rec.imu.ns - ref_ns).astype(np.float64) * 1e-9 - cam.timeshift_cam_imu_s
        end = first + readout_time_s(undist.row_delay_s, h)
        reasons = coverage_drops(first, end, imu_s, opts.max_imu_gap_s, "IMU")
    causes = ["imu" if r else None for r in reasons]
    if window is not None and needs_imu:
        lo, hi = float(window[0]), float(window[-1])
        span = (
            f"the pose network's IMU window ({lo:+.3f} .. {hi:+.3f} s around the frame's first row)"
        )
        more = coverage_drops(row0 + lo, row0 + hi, imu_s, opts.max_imu_gap_s, "IMU", span)
        for i, r in enumerate(more):
            if r and reasons[i] is None:
                reasons[i], causes[i] = r, "imu_window"
    keep = np.array([r is None for r in reasons], dtype=bool)
    skipped = [
        {"stamp_ns": int(rec.frame_ns[i]), "cause": causes[i], "reason": r}
        for i, r in enumerate(reasons)
        if r
    ]
    return FramePlan(ref_ns, stamp_row, ref_index, row0, out_ns, keep, skipped)


class _Timer:
    """Seconds and frames per stage (CUDA synchronised; a stage timed in several threads, such
    as ``write``, sums their seconds)."""

    def __init__(self, device: torch.device) -> None:
        self.device = device
        self.seconds: Counter[str] = Counter()
        self.frames: Counter[str] = Counter()
        self._lock = threading.Lock()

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
        with self._lock:
            self.seconds[stage] += time.perf_counter() - t0
            self.frames[stage] += frames

    def fps(self) -> dict[str, float]:
        return {
            s: self.frames[s] / self.seconds[s] if self.seconds[s] > 0 else math.nan
            for s in (*STAGES, *EXTRA_STAGES)
            if s in self.seconds
        }


@dataclass
class StreamState:
    """What a run of :func:`correct_recording` has done so far, kept up to date while frames
    stream, so that the caller can write a summary on every exit path (an error's included).

    Attributes:
        frames_total: frames of the recording. options: the run's options.
        plan: the frame plan (None until made).
        started: the resume check passed (nothing is written before).
        on_disk: frame indices whose output PNG exists (found at the start or written).
        resumed: frames found on disk at the start. written: frames written by this run.
        processed: frames corrected (written, or found on disk and redone for the callbacks).
        failed: frames that could not be corrected, ``{"stamp_ns", "cause", "reason"}``.
        timer: the stage timer. wall_s: seconds since the first batch (None before).
    """

    frames_total: int = 0
    options: dict[str, Any] = field(default_factory=dict)
    plan: FramePlan | None = None
    started: bool = False
    on_disk: set[int] = field(default_factory=set)
    resumed: int = 0
    written: int = 0
    processed: int = 0
    failed: list[dict[str, Any]] = field(default_factory=list)
    timer: _Timer | None = None
    t_start: float | None = None

    def skipped(self) -> list[dict[str, Any]]:
        """Every frame not corrected, with its cause and reason, in stamp order."""
        plan = [] if self.plan is None else self.plan.skipped
        return sorted([*plan, *self.failed], key=lambda f: f["stamp_ns"])

    def result(self) -> dict[str, Any]:
        """The run's part of ``summary.json`` (see :func:`correct_recording`)."""
        plan = self.plan
        wall = 0.0 if self.t_start is None else time.perf_counter() - self.t_start
        fps = self.timer.fps() if self.timer is not None else {}
        fps["total"] = self.processed / wall if wall > 0 and self.processed else math.nan
        seconds = {} if self.timer is None else {s: float(v) for s, v in self.timer.seconds.items()}
        kept = [] if plan is None else np.nonzero(plan.keep)[0].tolist()
        on_disk = [i for i in kept if i in self.on_disk]
        return {
            "frames_total": self.frames_total,
            "frames_considered": 0 if plan is None else len(plan.keep),
            "frames_written": self.written,
            "frames_resumed": self.resumed,
            "frames_skipped": self.skipped(),
            "fps": fps,
            "seconds": {**seconds, "wall": wall},
            "frames_processed": self.processed,
            "stamp_row": None if plan is None else plan.stamp_row,
            "out_ns": [int(plan.out_ns[i]) for i in on_disk],
            "row0_s": [float(plan.row0_s[i]) for i in on_disk],
            "ref_ns": None if plan is None else plan.ref_ns,
            "options": self.options,
        }


def check_inputs(
    rec: Recording, opts: CorrectOptions, pose: Network | None, depth: Network | None
) -> bool:
    """Refuse a recording the method cannot correct (no IMU for a method that reads it, no
    ``T_cam_imu``, a bottom-to-top readout for the networks), before anything is written;
    returns whether the method reads the IMU."""
    opts.validate()
    uses_nets = opts.method in ("network", "smarsc")
    if uses_nets and (pose is None or depth is None):
        raise CorrectError(f"method={opts.method} needs pose_ckpt=... and depth_ckpt=...")
    window = uses_nets and pose.imu_window is not None
    needs_imu = opts.method == "gyro" or (
        uses_nets and (pose.sensors != "none" or pose.gyro_prior or window)
    )
    if needs_imu and rec.imu is None:
        what = "method=gyro" if opts.method == "gyro" else (
            f"pose_ckpt={pose.path} (sensors={pose.sensors!r})"
        )  # fmt: skip
        raise CorrectError(f"{rec.root}: {what} needs IMU samples, and the recording has none")
    if window:
        _check_accelerometer(rec, pose)
    btt = rec.camera.readout_direction == "bottom_to_top"
    if uses_nets and btt and not window:
        raise CorrectError(
            f"{rec.camera.source}: the camera reads bottom-to-top; method={opts.method}'s "
            f"pose network ({pose.label}) was trained on top-to-bottom readouts (method=gyro and "
            "IMU-window pose networks, whose rows' times carry the direction, honour either)"
        )
    if needs_imu and rec.camera.T_cam_imu is None:
        raise CorrectError(
            f"{rec.camera.source}: no T_cam_imu (camera-IMU extrinsics); the IMU cannot be "
            "rotated into the camera (a Kalibr camchain-imucam.yaml has it)"
        )
    return needs_imu


def _check_accelerometer(rec: Recording, pose: Network) -> None:
    """An IMU-window network reads the accelerometer around the frame (its translation is the
    dead-reckoned accelerometer): refuse a recording whose IMU has none, or only zeros."""
    imu = rec.imu
    what = None
    if not imu.has_accelerometer:
        what = "has a gyroscope only (no accelerometer)"
    elif not np.any(imu.acc):
        what = "has accelerometer values that are all zero"
    elif not np.isfinite(imu.acc).all():
        what = "has non-finite accelerometer values"
    if what:
        raise CorrectError(
            f"{imu.source}: the recording's IMU {what}; pose_ckpt={pose.path} ({pose.label}, "
            "ImuWindowPoseNet) estimates the translation from the accelerometer around each "
            "frame: give a recording with one, or method=gyro (the rotation from the gyroscope "
            "alone)"
        )


def correct_recording(
    rec: Recording,
    out_dir: str | Path,
    undist: Undistortion,
    opts: CorrectOptions,
    pose: Network | None = None,
    depth: Network | None = None,
    on_frame: list[Callable[[FrameResult], None]] | None = None,
    need_all: bool = False,
    state: StreamState | None = None,
    write_frames: bool = True,
    colour: bool = False,
) -> dict[str, Any]:
    """Correct the frames of ``rec`` into ``out_dir/frames/<out_ns>.png`` (19-digit stamps,
    ``src.inference.outdir.frame_path``).

    The caller holds ``out_dir``'s lock (``src.inference.outdir.OutDirLock``; ``run_correct``
    does), so the stray temporary files swept here are no other run's.

    Args:
        rec: the recording.
        out_dir: output folder (``frames/`` and ``settings.json`` are written here).
        undist: the resampling to the output camera (the networks' input camera for
            ``network`` / ``smarsc``).
        opts: the options.
        pose, depth: the networks of ``network`` / ``smarsc``.
        on_frame: called with every corrected frame in order (frames found on disk included);
            a callback whose ``needs_rs`` attribute is False gets ``rs=None`` from
            ``method=gyro`` when no other asks for it (no RS image is made).
        need_all: process the frames found on disk too (their PNG is not rewritten), for
            callbacks that need each frame's flow.
        state: filled while the run goes (:class:`StreamState`), for a summary on any exit.
        write_frames: False: no PNG is written (``frames=false``: the callbacks, a video, are
            the output; every frame counts as output once they had it, none is resumed).
        colour: read the frames in colour (:func:`frame_channels` 3) and correct every channel
            (``method=gyro``: one remap of the colour image; the networks see its grey version
            and their flow warps the colour image); the outputs are ``(H, W, 3)`` BGR.

    Returns:
        The run's part of ``summary.json``: frame counts, skipped frames with their cause
        (``imu``: the IMU does not cover the readout; ``image``: it cannot be read) and reason,
        frames/s and seconds per stage, the corrected frames' stamps (``out_ns`` of the frames
        on disk, in order).

    Raises:
        FrameError: a frame cannot be read and ``opts.on_bad_frame == "stop"``.
        OutDirError: ``out_dir`` holds frames made otherwise (``src.inference.outdir``).
    """
    needs_imu = check_inputs(rec, opts, pose, depth)
    state = StreamState() if state is None else state
    state.frames_total, state.options = len(rec), asdict(opts)
    out = Path(out_dir)
    window = pose.window_offsets if pose is not None and opts.method != "gyro" else None
    plan = frame_plan(rec, undist, opts, needs_imu, window)
    state.plan = plan
    todo = np.nonzero(plan.keep)[0].tolist()
    paths = {i: frame_path(out, plan.out_ns[i]) for i in todo}
    done = _begin(
        rec, out, undist, opts, pose, depth, needs_imu, state, paths, write_frames, colour
    )
    timer = state.timer = _Timer(torch.device(opts.device))
    corrector = _BatchCorrector(rec, undist, opts, plan, timer, pose, depth, needs_imu, window,
                                colour)  # fmt: skip
    callbacks = list(on_frame or [])
    work = todo if (need_all or callbacks) else [i for i in todo if i not in done]
    batches = [work[j : j + opts.batch_size] for j in range(0, len(work), opts.batch_size)]
    bar = tqdm(total=len(todo), initial=len(todo) - len(work), desc="correct", unit="frame",
               disable=not opts.progress)  # fmt: skip
    state.t_start = time.perf_counter()
    try:
        _stream(corrector, batches, done, paths, state, callbacks, bar, need_all, write_frames)
    finally:
        bar.close()
    return state.result()


def _begin(
    rec: Recording,
    out: Path,
    undist: Undistortion,
    opts: CorrectOptions,
    pose: Network | None,
    depth: Network | None,
    needs_imu: bool,
    state: StreamState,
    paths: dict[int, Path],
    write_frames: bool,
    colour: bool,
) -> set[int]:
    """Before the first frame: ``out/frames`` made, stray temporary files swept, the resume
    check passed (``src.inference.outdir.check_resume``: frames on disk made otherwise are
    refused) and the skipped frames reported; returns the frames already on disk."""
    plan = state.plan
    if write_frames:
        (out / "frames").mkdir(parents=True, exist_ok=True)
    remove_stray_temps(out)
    done = {i for i in paths if write_frames and paths[i].is_file()}
    key = resume_key(rec, undist, opts, plan.stamp_row, {"pose": pose, "depth": depth}, needs_imu,
                     channels=3 if colour else 1)  # fmt: skip
    info = {
        "input": str(rec.root.resolve()),
        "networks": {k: str(n.path.resolve()) for k, n in (("pose", pose), ("depth", depth)) if n},
    }
    check_resume(out, key, input_files(rec), done, rec.root, info)
    state.started = True
    state.on_disk |= done
    state.resumed = len(done)
    if plan.skipped:
        causes = Counter(f["reason"] for f in plan.skipped)
        log.warning(
            f"{len(plan.skipped)} of {len(plan.keep)} frames skipped: "
            + "; ".join(f"{n} {r}" for r, n in causes.items())
            + f" (max_imu_gap_s={opts.max_imu_gap_s:g}; the stamps are in summary.json)"
        )
    return done


class _BatchCorrector:
    """The correction of one batch of frames, set up once per run: the frames read
    (:meth:`load`, in the reader thread) and corrected (:meth:`correct`: ``method=gyro``'s one
    remap of each raw image, ``src.inference.gyro_remap``, or the networks',
    :meth:`network_batch`)."""

    def __init__(
        self,
        rec: Recording,
        undist: Undistortion,
        opts: CorrectOptions,
        plan: FramePlan,
        timer: _Timer,
        pose: Network | None,
        depth: Network | None,
        needs_imu: bool,
        window: np.ndarray | None,
        colour: bool,
    ) -> None:
        self.rec, self.undist, self.opts, self.plan, self.timer = rec, undist, opts, plan, timer
        self.pose, self.depth, self.window, self.colour = pose, depth, window, colour
        self.dev = dev = torch.device(opts.device)
        h = undist.size[1]
        self.k = torch.tensor(undist.intrinsics, dtype=torch.float32, device=dev)[None]
        self.lut = torch.from_numpy(undist.lut).to(dev)
        dt = float(undist.row_delay_s)
        # each output row's capture time after raw row 0's (negative bottom-to-top)
        rows = row_time_s(0.0, np.arange(h, dtype=np.float64), dt, rec.camera.readout_direction, h)
        self.rows = rows - rows[0]
        # the time from one output row to the next (negative bottom-to-top: an IMU-window
        # network's rows' poses follow the rows' times)
        self.row_step = float(self.rows[1] - self.rows[0]) if h > 1 else dt
        self.imu_samples = None
        if needs_imu and opts.method != "gyro":
            # rotated into the camera once (row_imu then applies the identity)
            self.imu_samples = (*camera_imu(rec, plan.ref_ns), np.eye(3))
        # an IMU-window network whose window's specific force is the camera centre's: this rig's
        self.lever = None
        if window is not None and pose.imu_window.get("lever_arm"):
            self.lever = camera_lever_arm(rec.camera.T_cam_imu)
        # method=gyro: one remap of each raw image (src.inference.gyro_remap), no undistorted image
        self.gyro = None
        if opts.method == "gyro":
            self.gyro = GyroRemap(rec, undist, plan.ref_ns, plan.ref_index, iters=opts.iters)

    def load(self, batch: list[int]) -> tuple[list[int], list[np.ndarray], list[tuple[int, str]]]:
        """The batch's frames that read, their images (raw for ``method=gyro``, else in the
        output camera), and the failures."""
        ok, images, failed = [], [], []
        for i in batch:
            with self.timer("read", 1):
                try:
                    raw = read_raw_frame(self.rec, i, self.colour)
                except (ImageReadError, FileNotFoundError) as err:
                    failed.append((i, str(err)))
                    continue
            if self.gyro is not None:
                images.append(raw)
                ok.append(i)
                continue
            with self.timer("undistort", 1):
                images.append(self.undist.apply(raw))
            ok.append(i)
        return ok, images, failed

    def correct(
        self, images: list[np.ndarray], batch: list[int], needs_rs: bool, need_all: bool
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """``(corrected, rs, flows)`` of the batch's frames (``method=gyro``: ``rs`` only when
        ``needs_rs``, ``flows`` only when ``need_all``)."""
        if self.gyro is not None:
            return self.gyro.correct_batch(
                images, self.plan.row0_s[batch], self.timer, rs=needs_rs, flow=need_all
            )
        return self.network_batch(images, batch)

    def network_batch(
        self, images: list[np.ndarray], batch: list[int]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``network`` / ``smarsc``: depth and row poses -> forward flow -> corrected frames;
        ``(corrected, rs, flows)``."""
        dev, timer, opts, plan, colour = self.dev, self.timer, self.opts, self.plan, self.colour
        B = len(batch)
        rs = torch.from_numpy(np.stack(images)).to(dev)
        grey = rs
        if colour:  # the networks see grey (their training input); the flow warps the colour
            grey = torch.from_numpy(np.stack([cv2.cvtColor(im, cv2.COLOR_BGR2GRAY)
                                              for im in images])).to(dev)  # fmt: skip
        imu = imu_window = None
        if self.imu_samples is not None:
            with timer("imu", B):
                times = plan.row0_s[batch][:, None] + self.rows[None, :]
                imu_s, gyr, acc, R = self.imu_samples
                imu = torch.from_numpy(row_imu(imu_s, gyr, acc, R, times)).float().to(dev)
                if self.window is not None:  # the IMU around each frame's first row, float64
                    win = window_samples(imu_s, gyr, acc, R, plan.row0_s[batch], self.window,
                                         self.lever)  # fmt: skip
                    imu_window = torch.from_numpy(win).to(dev)
        row_delay_s = torch.full((B,), self.row_step, device=dev)
        image = grey[:, None].float() / 255.0
        with timer("depth_net", B):
            d = depth_of(self.depth, image, self.k, opts.depth_max_width)
        with timer("pose_net", B):
            poses = self.pose(image, imu, row_delay_s, imu_window).to(dev)
        with timer("projection", B):
            poses = _rereference(poses, plan.ref_index)
            flow = rs_to_gs_flow(d, poses, self.k.expand(B, 4), self.lut)
        with timer("correction", B):
            source = rs.permute(0, 3, 1, 2) if colour else rs  # (B, 3, H, W): every channel
            corrected = correct_image(source, flow, iters=opts.iters)
            corrected = (corrected.permute(0, 2, 3, 1) if colour else corrected).cpu().numpy()
        return corrected, rs.cpu().numpy(), flow.float().cpu().numpy()


def _stream(
    corrector: _BatchCorrector,
    batches: list[list[int]],
    done: set[int],
    paths: dict[int, Path],
    state: StreamState,
    callbacks: list[Callable[[FrameResult], None]],
    bar: tqdm,
    need_all: bool,
    write_frames: bool,
) -> None:
    """The batch loop: the next batch read in a worker thread while this one is corrected,
    every corrected frame handed to the callbacks in order, then written by ``_WRITERS``
    threads (at most ``2 * batch_size`` writes pending); frames that do not read are skipped
    with their reason (``on_bad_frame=stop``: :class:`FrameError`)."""
    rec, plan, opts, timer = corrector.rec, corrector.plan, corrector.opts, corrector.timer
    needs_rs = any(getattr(cb, "needs_rs", True) for cb in callbacks)
    stored = threading.Lock()  # _WRITERS threads count the frames on disk

    def store(i: int, image: np.ndarray | None) -> None:
        if image is not None:
            with timer("write", 1):
                save_png_atomic(paths[i], image)
        with stored:
            state.on_disk.add(i)
            state.written += 1

    with (
        ThreadPoolExecutor(1) as reader,
        ThreadPoolExecutor(_WRITERS) as writer,
        torch.inference_mode(),
    ):
        pending: list[Future] = []
        ahead = reader.submit(corrector.load, batches[0]) if batches else None
        for b in range(len(batches)):
            batch, images, failed = ahead.result()
            ahead = reader.submit(corrector.load, batches[b + 1]) if b + 1 < len(batches) else None
            for i, reason in failed:
                stamp = int(rec.frame_ns[i])
                state.failed.append({"stamp_ns": stamp, "cause": "image", "reason": reason})
                bar.update(1)
                if opts.on_bad_frame == "stop":
                    raise FrameError(f"{reason} (frame {stamp}; stopped: on_bad_frame=stop)")
                log.warning(f"frame {stamp} skipped: {reason}")
            if not batch:
                continue
            corrected, rs_np, flows = corrector.correct(images, batch, needs_rs, need_all)
            for j, i in enumerate(batch):
                fresh = i not in done
                result = FrameResult(
                    index=i,
                    stamp_ns=int(rec.frame_ns[i]),
                    out_ns=int(plan.out_ns[i]),
                    rs=None if rs_np is None else rs_np[j],
                    corrected=corrected[j],
                    flow=None if flows is None else flows[j],
                    row0_s=float(plan.row0_s[i]),
                    written=fresh,
                )
                if callbacks:
                    with timer("callbacks", 1):
                        for cb in callbacks:
                            cb(result)
                if fresh:  # after the callbacks: no frame on disk that a score lacks
                    image = corrected[j] if write_frames else None
                    pending.append(writer.submit(store, i, image))
            state.processed += len(batch)
            while len(pending) > 2 * opts.batch_size:
                pending.pop(0).result()
            bar.update(sum(1 for i in batch if i not in done))
        for fut in pending:
            fut.result()


def depth_of(
    depth: Network, image: torch.Tensor, intrinsics: torch.Tensor, max_width: int | None
) -> torch.Tensor:
    """The depth network's depth ``(B, H, W)`` (m) of ``image (B, 1, H, W)`` whose camera has
    ``intrinsics (1, 4)``.

    A canonical-camera network (``Network.canonical_focal_px``, one network for any camera)
    sees the image area-resized to at most ``max_width`` pixels wide (the widths it was trained
    on; the intrinsics scaled with it, ``src.data.rectify.scale_intrinsics``) and its depth is
    upsampled back bilinearly; an exported one sees it at the size it was exported at. Any other
    depth network sees the image as it is.
    """
    b, _, h, w = image.shape
    size = (w, h)
    if depth.canonical_focal_px is not None:
        if depth.fixed_size is not None:  # an exported one: the size it was exported at
            size = depth.fixed_size
        elif max_width is not None and w > int(max_width):
            size = (int(max_width), max(2, round(h * int(max_width) / w)))
    if size == (w, h):
        return depth(image, intrinsics=intrinsics.expand(b, 4)).to(image.device)
    ks = scale_intrinsics(intrinsics[0].double().cpu().numpy(), (w, h), size)
    ks = torch.as_tensor(ks, dtype=torch.float32, device=image.device).expand(b, 4)
    small = F.interpolate(image, size=size[::-1], mode="area")
    d = depth(small, intrinsics=ks).to(image.device)
    return F.interpolate(d[:, None], size=(h, w), mode="bilinear", align_corners=False)[:, 0]


def _rereference(poses: torch.Tensor, ref_index: int) -> torch.Tensor:
    """Row poses relative to row 0 ``(B, R, 6)`` -> relative to row ``ref_index``:
    ``T'_v = T_ref^-1 T_v`` (the GS camera at the reference row's pose)."""
    if ref_index == 0:
        return poses
    ref = pose6_inverse(poses[:, ref_index : ref_index + 1]).expand_as(poses)
    return pose6_compose(ref.contiguous(), poses)
