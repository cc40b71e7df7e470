"""The processing of one raw sequence into the processed layout (paper §3.1), frame by frame.

Per sequence: rectification (step 1), row times and readout coverage (frames whose readout is not
covered by mocap and IMU are dropped), row poses (step 2) and row IMU (step 3), written in chunks.
Then per kept frame: GS0 <-> RS flow (4), consistency filter and triangulation (5), RS -> GS1 flow
(6), GS1 image (7), constant-velocity flow (8), written atomically. Memory is bounded by one frame
(plus one chunk of rows), whatever the sequence length.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from src.correction import correct_image
from src.data.images import read_gray
from src.data.prepare.flow import FlowEstimator, consistency_mask
from src.data.prepare.gs_flow import constant_velocity_flow, gs1_flow
from src.data.prepare.triangulate import triangulate_rows
from src.data.prepare.writer import SequenceWriter
from src.data.rectify import StereoRectification, build_rectification
from src.data.row_imu import cam1rect_from_imu, imu_from_cam1rect, row_imu
from src.data.row_poses import PoseSpline, readout_drops, row_poses, row_times_s
from src.data.tumrs import RawSequence
from src.formats.sensor import processed_row_delay_s
from src.geometry import (
    matrix_to_quaternion_xyzw,
    pinhole_unproject,
    pixel_grid,
    pose6_to_matrix,
)
from src.utils.tables import rich_table

__all__ = [
    "FrameProcessor",
    "PrepareOptions",
    "SeqSummary",
    "kept_frames",
    "prepare_sequence",
    "progress_bars",
    "summary_table",
]

FORMAT_VERSION = 1
_NOT_CONTENT = ("torch_threads", "cv2_threads")  # options that do not change the output
_ROW_CHUNK = 256  # frames per chunk of the row-pose / row-IMU pass


def _content_options(opts: PrepareOptions, raw) -> dict[str, Any]:
    """The options that change the output, for the processed folder's settings: the timing a
    ``timing_camchain`` gave (the values, not its path), recorded only when one is given, so
    that folders processed before the option existed stay valid."""
    out = {k: v for k, v in asdict(opts).items() if k not in _NOT_CONTENT}
    if out.pop("timing_camchain") is not None:
        out["timing_camchain"] = {
            "timeshift_cam_imu_s": float(raw.calib.cam1.timeshift_cam_imu),
            "row_delay_s": float(raw.row_delay_s),
        }
    return out


@dataclass(frozen=True)
class PrepareOptions:
    """Settings of the processing (conf/prepare.yaml).

    Attributes:
        consistency_px: forward-backward flow consistency threshold (pixels).
        min_parallax_deg: triangulation rejects rays closer than this angle.
        balance, fov_scale: ``cv2.fisheye.stereoRectify``'s.
        max_mocap_gap_s, max_imu_gap_s: a frame whose readout overlaps a longer gap between
            samples is dropped.
        row_delay_s: raw row delay override (default: the reader's,
            :func:`src.formats.sensor.row_delay_from_readout`).
        timing_camchain: a Kalibr camchain whose rolling-shutter camera's
            ``timeshift_cam_imu`` and readout replace every sequence's own
            (:func:`src.data.tumrs.reader.read_rs_timing`): a rig calibrated once, e.g. by
            ``python -m src.calibrate input=<raw>/dataset-seqN out_dir=<dir>`` (its
            ``<dir>/camchain-imucam.yaml``); ``row_delay_s`` still wins when set. The values
            read, not the path, are the processed folder's settings.
        max_frames: process only the first ``max_frames`` kept frames (None = all).
        correction_iters: fixed-point iterations of the flow inversion (GS1 image).
        mocap_smoothing: denoising of the mocap samples before the splines: a smoothing
            ``lam`` (default 3e-5, chosen on simulated handheld sequences: GS1-flow error
            0.076-0.099 px against 0.095-0.133 px with ``"gcv"`` and 0.64 px without smoothing),
            ``"gcv"`` (lam by generalised cross-validation per component; adapts to the noise,
            ~60x slower: ~8 s per component per 100 s of mocap) or None (interpolate the raw
            samples, as the paper's scripts); see :meth:`src.data.row_poses.PoseSpline.fit`.
        torch_threads, cv2_threads: threads of torch (geometry steps) and OpenCV (rectification,
            DIS flow) while the pipeline runs (None = leave as is). The two stages already run
            in parallel (the next frame's flow while this frame's geometry), so 1 + 1 uses two
            cores without oversubscription. They do not change the output.
    """

    consistency_px: float = 1.0
    min_parallax_deg: float = 0.1
    balance: float = 0.0
    fov_scale: float = 1.0
    max_mocap_gap_s: float = 0.05
    max_imu_gap_s: float = 0.05
    row_delay_s: float | None = None
    timing_camchain: str | None = None
    max_frames: int | None = None
    correction_iters: int = 4
    mocap_smoothing: str | float | None = 3e-5
    torch_threads: int | None = 1
    cv2_threads: int | None = 1


@dataclass
class SeqSummary:
    """Closing summary of one sequence.

    Attributes:
        seq_id: N.
        out_dir: the ``seq<NN>`` folder.
        frames_read: raw frames listed.
        frames_kept: frames in the processed sequence (``n``).
        dropped: reason -> count of the frames dropped.
        frames_written: frames processed in this run.
        frames_resumed: frames found finished and skipped.
        depth_valid_share: mean share of pixels with a depth over the frames written in this run.
        seconds: wall time of this run.
        step_seconds: wall time per step in this run.
    """

    seq_id: int
    out_dir: str
    frames_read: int
    frames_kept: int
    dropped: dict[str, int] = field(default_factory=dict)
    frames_written: int = 0
    frames_resumed: int = 0
    depth_valid_share: float | None = None
    seconds: float = 0.0
    step_seconds: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class FrameProcessor:
    """Steps 1 and 4-8 of one frame (:meth:`front`: rectification and optical flow;
    :meth:`geometry`: filter, triangulation, GS1 flow and its CV variant, GS1 image), with per-step
    wall-time accounting (``seconds``; ``on_step`` is called after each step).

    Args:
        rect: the rig's rectification.
        flow: the optical-flow estimator.
        opts: the options.
    """

    STEPS = ("rectify", "flow", "triangulate", "gs1_flow", "gs1_image", "cv_flow")

    def __init__(self, rect: StereoRectification, flow: FlowEstimator, opts: PrepareOptions):
        self.rect = rect
        self.flow = flow
        self.opts = opts
        w, h = rect.size
        self.k_rs = torch.from_numpy(rect.intrinsics)[None]
        self.k_gs0 = torch.from_numpy(rect.intrinsics_cam0)[None]
        self.lut = torch.from_numpy(rect.lut)
        self.T_rig = torch.from_numpy(rect.T_cam0rect_cam1rect)
        self.valid_rs = torch.from_numpy(rect.valid_cam1)
        self.valid_gs0 = torch.from_numpy(rect.valid_cam0)
        self.grid = pixel_grid(h, w, dtype=torch.float64)
        self.rays_rs = pinhole_unproject(
            self.grid, torch.ones(h, w, dtype=torch.float64), self.k_rs
        )
        self.seconds: Counter[str] = Counter()
        self.on_step: Callable[[str], None] | None = None

    @contextmanager
    def _timed(self, step: str) -> Iterator[None]:
        t0 = time.perf_counter()
        yield
        self.seconds[step] += time.perf_counter() - t0
        if self.on_step is not None:
            self.on_step(step)

    def rectify(self, raw_rs: np.ndarray, raw_gs0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step 1 on one frame's raw images: rectified (RS, GS0), ``(H, W)`` uint8 each."""
        with self._timed("rectify"):
            return self.rect.rectify(raw_rs, 1), self.rect.rectify(raw_gs0, 0)

    def geometry(
        self, rs: np.ndarray, forward: np.ndarray, backward: np.ndarray, poses: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Steps 5-8 from the rectified RS image, the flows and the row poses.

        Args:
            rs: ``(H, W)`` uint8 rectified RS image.
            forward, backward: ``(H, W, 2)`` flows RS -> GS0 and GS0 -> RS.
            poses: ``(H, 6)`` row poses of the frame.

        Returns:
            ``(depth, flow, flow_cv, image_gs)`` numpy: ``(H, W)`` float64, ``(H, W, 2)`` float64
            twice, ``(H, W)`` uint8.
        """
        with self._timed("triangulate"):
            # the filter in the flows' float32, the triangulation in float64
            fw = torch.from_numpy(forward)[None]
            bw = torch.from_numpy(backward)[None]
            keep = consistency_mask(fw, bw, self.opts.consistency_px, self.valid_gs0)
            keep &= self.valid_rs
            uv_gs0 = torch.where(keep[..., None], self.grid + fw.to(torch.float64), float("nan"))
            pose6 = torch.from_numpy(np.asarray(poses, dtype=np.float64))[None]
            rows = self.T_rig @ pose6_to_matrix(pose6)  # (1, H, 4, 4)
            depth = triangulate_rows(
                uv_gs0,
                rows,
                self.k_rs,
                self.k_gs0,
                self.lut,
                self.opts.min_parallax_deg,
                rays_rs=self.rays_rs,
            )
        with self._timed("gs1_flow"):
            flow = gs1_flow(depth, pose6, self.k_rs, self.lut)
        with self._timed("cv_flow"):
            flow_cv = constant_velocity_flow(depth, pose6, self.k_rs, self.lut)
        with self._timed("gs1_image"):
            image_gs = correct_image(
                torch.from_numpy(rs)[None], flow.float(), iters=self.opts.correction_iters
            )
        return depth[0].numpy(), flow[0].numpy(), flow_cv[0].numpy(), image_gs[0].numpy()

    def front(
        self, raw_rs: np.ndarray, raw_gs0: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Steps 1 and 4 of one frame: rectified RS and GS0 images, flows RS -> GS0 and back."""
        rs, gs0 = self.rectify(raw_rs, raw_gs0)
        with self._timed("flow"):
            forward, backward = self.flow.pair(rs, gs0)
        return rs, gs0, forward, backward


def progress_bars(enabled: bool = True) -> Progress:
    """The rich progress display of the pipeline (``enabled=False``: silent)."""
    return Progress(
        TextColumn("{task.description:<28}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        disable=not enabled,
    )


def kept_frames(raw: RawSequence, height: int, opts: PrepareOptions) -> tuple[np.ndarray, dict]:
    """Indices of the raw frames whose readout mocap and IMU cover, and the drop reasons.

    Returns:
        ``(kept, dropped)``: ``(n,)`` int64 raw indices (after ``opts.max_frames``), and reason ->
        count.
    """
    h_raw = raw.calib.cam1.resolution[1]
    dt = processed_row_delay_s(raw.row_delay_s, h_raw, height)
    sensors = {
        "mocap": (raw.mocap_ns, opts.max_mocap_gap_s),
        "IMU": (raw.imu_ns, opts.max_imu_gap_s),
    }
    reasons = readout_drops(raw.frame_ns, height, dt, int(raw.frame_ns[0]), sensors)
    kept = np.array([j for j, r in enumerate(reasons) if r is None], dtype=np.int64)
    dropped = dict(Counter(r for r in reasons if r is not None))
    if opts.max_frames is not None and len(kept) > opts.max_frames:
        dropped["beyond max_frames"] = len(kept) - int(opts.max_frames)
        kept = kept[: int(opts.max_frames)]
    return kept, dropped


def _write_rows(
    raw: RawSequence,
    rect: StereoRectification,
    kept: np.ndarray,
    writer: SequenceWriter,
    progress: Progress,
    opts: PrepareOptions,
) -> None:
    """Steps 2-3: row poses, row IMU and first-row world poses of the kept frames, in chunks."""
    h = rect.size[1]
    h_raw = raw.calib.cam1.resolution[1]
    dt = processed_row_delay_s(raw.row_delay_s, h_raw, h)
    ref = int(raw.frame_ns[0])
    spline = PoseSpline.fit(raw.mocap_ns, raw.mocap_t, raw.mocap_q_wxyz, ref, opts.mocap_smoothing)
    T_imu_cam1rect = imu_from_cam1rect(rect, raw.calib)
    R_cam1rect_imu = cam1rect_from_imu(rect, raw.calib)
    imu_s = (raw.imu_ns - ref) * 1e-9
    n = len(kept)
    poses_out = writer.open_rows("row_poses", n, h)
    imu_out = writer.open_rows("row_imu", n, h)
    world = np.zeros((n, 7))
    t_poses = progress.add_task("  2 row poses", total=n)
    t_imu = progress.add_task("  3 row IMU", total=n)
    for c0 in range(0, n, _ROW_CHUNK):
        idx = kept[c0 : c0 + _ROW_CHUNK]
        sl = slice(c0, c0 + len(idx))
        times = row_times_s(raw.frame_ns[idx], h, dt, ref)
        pose6, t_w_c0 = row_poses(spline, times, T_imu_cam1rect)
        poses_out[sl] = pose6
        world[sl, :3] = t_w_c0[:, :3, 3]
        world[sl, 3:] = matrix_to_quaternion_xyzw(torch.from_numpy(t_w_c0[:, :3, :3])).numpy()
        progress.advance(t_poses, len(idx))
        imu_out[sl] = row_imu(imu_s, raw.gyro, raw.acc, R_cam1rect_imu, times)
        progress.advance(t_imu, len(idx))
    for task in (t_poses, t_imu):
        progress.remove_task(task)
    writer.commit_rows("row_poses", poses_out)
    writer.commit_rows("row_imu", imu_out)
    writer.write_sequence(rect.camera, rect.lut, kept, world)


def prepare_sequence(
    raw: RawSequence,
    out_dir: str | Path,
    size: tuple[int, int],
    flow: FlowEstimator,
    opts: PrepareOptions,
    progress: Progress | None = None,
) -> SeqSummary:
    """Process one raw sequence into ``<out_dir>/seq<NN>/cam1`` (resumable).

    Args:
        raw: the raw sequence (``src.data.tumrs.read_sequence``).
        out_dir: root of the processed set.
        size: output (W, H).
        flow: the flow estimator (its ``config`` is recorded in the meta file).
        opts: the options.
        progress: a rich Progress to add the bars to (None: no bars).

    Returns:
        The :class:`SeqSummary` (also written to ``prepare_summary.json``).
    """
    t_start = time.perf_counter()
    progress = progress or progress_bars(False)
    writer = SequenceWriter(out_dir, raw.seq_id)
    label = f"seq{raw.seq_id:02d}"
    w, h = int(size[0]), int(size[1])
    kept, dropped = kept_frames(raw, h, opts)
    summary = SeqSummary(
        seq_id=raw.seq_id,
        out_dir=str(writer.seq_dir),
        frames_read=len(raw.frame_ns),
        frames_kept=len(kept),
        dropped=dropped,
    )
    writer.prepare_folders()
    writer.check_meta(
        {
            "format_version": FORMAT_VERSION,
            "resolution": [w, h],
            # seconds between processed rows, read by every consumer (ProcessedSequence.row_delay_s)
            "row_delay_s": processed_row_delay_s(raw.row_delay_s, raw.calib.cam1.resolution[1], h),
            "options": _content_options(opts, raw),
            "flow": flow.config,
            "raw": {
                "frames": len(raw.frame_ns),
                "first_ns": int(raw.frame_ns[0]),
                "last_ns": int(raw.frame_ns[-1]),
                "row_delay_s": raw.row_delay_s,
            },
        }
    )
    steps = progress.add_task(f"{label} set-up steps 1-3", total=3)
    t0 = time.perf_counter()
    rect = build_rectification(raw.calib, (w, h), opts.balance, opts.fov_scale)
    progress.advance(steps)
    _write_rows(raw, rect, kept, writer, progress, opts)
    progress.advance(steps, 2)
    summary.step_seconds["setup"] = time.perf_counter() - t0
    poses = np.load(writer.file("row_poses"), mmap_mode="r")

    proc = FrameProcessor(rect, flow, opts)
    frames = progress.add_task(f"{label} frames", total=len(kept))
    step_tasks = {
        s: progress.add_task(f"  {i} {s}", total=len(kept))
        for i, s in zip((1, 4, 5, 6, 7, 8), FrameProcessor.STEPS, strict=True)
    }
    proc.on_step = lambda step: progress.advance(step_tasks[step])
    shares = []
    todo = []
    for i, j in enumerate(kept):
        if writer.frame_done(i):
            summary.frames_resumed += 1
            progress.advance(frames)
            for task in step_tasks.values():
                progress.advance(task)
        else:
            todo.append((i, int(j)))

    def load(j: int):
        raw_rs = read_gray(raw.cam1_images[j], tuple(raw.calib.cam1.resolution))
        raw_gs0 = read_gray(raw.cam0_images[j], tuple(raw.calib.cam0.resolution))
        return proc.front(raw_rs, raw_gs0)

    # two stages on two cores: the next frame's reading, rectification and optical flow (OpenCV,
    # GIL released) run in a worker thread while this thread does the current frame's geometry
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending = pool.submit(load, todo[0][1]) if todo else None
        for k, (i, _) in enumerate(todo):
            rs, _gs0, forward, backward = pending.result()
            pending = pool.submit(load, todo[k + 1][1]) if k + 1 < len(todo) else None
            depth, flow_gs, flow_cv, image_gs = proc.geometry(rs, forward, backward, poses[i])
            writer.write_frame(i, rs, image_gs, depth, flow_gs, flow_cv)
            shares.append(float(np.isfinite(depth).mean()))
            summary.frames_written += 1
            progress.advance(frames)
    if shares:
        summary.depth_valid_share = float(np.mean(shares))
    for task in (steps, *step_tasks.values()):
        progress.remove_task(task)
    summary.step_seconds.update({k: float(v) for k, v in proc.seconds.items()})
    summary.seconds = time.perf_counter() - t_start
    writer.write_summary(summary.as_dict())
    return summary


def summary_table(summaries: Iterable[SeqSummary]):
    """The closing summary: one row per sequence (frames read, kept, dropped and why)."""
    header = ["seq", "read", "kept", "dropped (why)", "written", "resumed", "depth px", "s/frame"]
    rows = []
    for s in summaries:
        why = ", ".join(f"{n} {r}" for r, n in sorted(s.dropped.items())) or "-"
        share = "-" if s.depth_valid_share is None else f"{100 * s.depth_valid_share:.1f}%"
        per = "-" if not s.frames_written else f"{s.seconds / s.frames_written:.3f}"
        rows.append(
            [
                f"{s.seq_id:02d}",
                str(s.frames_read),
                str(s.frames_kept),
                f"{s.frames_read - s.frames_kept} ({why})" if s.dropped else "0",
                str(s.frames_written),
                str(s.frames_resumed),
                share,
                per,
            ]
        )
    return rich_table(header, rows, title="prepare: summary per sequence", left=[3])
