"""The full test-time pipeline of paper §4.2 on processed sequences, with reference methods.

Per batch of RS frames: RsDepthNet's depth (or the ground-truth depth with ``depth="gt"``, which
isolates the pose network), each pose network's row poses -> flow by
``src.geometry.rs_to_gs_flow``; the references need no training (``src.evaluation.references``):
``gyro`` (row gyroscope integrated from row 0, rotation-only flow) and ``oracle`` (ground-truth
row poses with the depth in use). Every flow is scored against the ground-truth flow (EPE per
image, ``src.evaluation.metrics``); the first method's flow corrects the RS image
(``src.correction.correct_image``), which is written as PNG and scored by PSNR / SSIM against GS1.

Timings (seconds and frames per stage, the first batch left out as warm-up when there are more):
``depth_net``, ``<method>/pose_net``, ``<method>/projection``, ``gyro``, ``oracle``, ``correction``.

Conventions: flows ``(B, H, W, 2)`` (du, dv) in pixels, NaN = unknown; networks predict row poses
scaled by ``POSE_SCALE`` (divided out here); the processed IMU is already in the rectified cam1
frame (gx, gy, gz, ax, ay, az).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader
from tqdm import tqdm

from src.correction.inverse_warp import correct_image
from src.data.datamodules.processed import ProcessedFrames
from src.data.processed import ProcessedSequence
from src.evaluation.figures import save_png
from src.evaluation.metrics import SequenceScores, epe_per_image, image_quality
from src.formats.processed import POSE_SCALE, select_imu
from src.geometry import rs_to_gs_flow
from src.geometry.imu import gyro_flow
from src.models.checkpoints import LoadedModel
from src.utils.errors import UserError

log = logging.getLogger(__name__)

__all__ = [
    "REFERENCES",
    "SequenceRun",
    "StageTimer",
    "corrected_path",
    "evaluate_sequence",
    "image_quality",
]

REFERENCES = ("gyro", "oracle")


def corrected_path(folder: Path, frame: int) -> Path:
    """The corrected image of processed frame ``frame`` in ``folder``: ``<frame>.png``, named as
    the processed layout names the frame's RS image (``images/<frame>.png``)."""
    return Path(folder) / f"{int(frame)}.png"


class StageTimer:
    """Wall-clock seconds and frames per named stage (CUDA synchronised when on a GPU)."""

    def __init__(self, device: torch.device) -> None:
        self.device = device
        self.seconds: dict[str, float] = {}
        self.frames: dict[str, int] = {}
        self.enabled = True

    @contextmanager
    def __call__(self, stage: str, frames: int):
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        t0 = time.perf_counter()
        yield
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        if self.enabled:
            self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - t0
            self.frames[stage] = self.frames.get(stage, 0) + frames

    def fps(self) -> dict[str, float]:
        """Frames per second of every stage."""
        return {
            s: self.frames[s] / self.seconds[s] if self.seconds[s] > 0 else math.nan
            for s in self.seconds
        }

    def merge(self, other: StageTimer) -> None:
        for s, v in other.seconds.items():
            self.seconds[s] = self.seconds.get(s, 0.0) + v
            self.frames[s] = self.frames.get(s, 0) + other.frames[s]


@dataclass
class SequenceRun:
    """Results of one sequence: scores, image quality, timings and written images."""

    scores: SequenceScores
    quality: dict[str, np.ndarray] = field(default_factory=dict)
    timer: StageTimer | None = None
    images: list[Path] = field(default_factory=list)


def _frames_dataset(seq: ProcessedSequence, cache_dir: str | Path | None) -> ProcessedFrames:
    pack = seq.pack(cache_dir=cache_dir, progress=False)
    return ProcessedFrames([seq], [pack], [np.arange(seq.n_frames)], sensors="full", with_gs=True)


def _methods(
    pose_models: Mapping[str, LoadedModel],
    depth_model: LoadedModel | None,
    references: Sequence[str],
    depth: str,
    save_images: str,
) -> list[str]:
    """The methods :func:`evaluate_sequence` scores (the pose models', then the references), its
    options checked first (one :class:`UserError` naming the bad one)."""
    unknown = sorted(set(references) - set(REFERENCES))
    if unknown:
        raise UserError(f"references: unknown {unknown}, known: {list(REFERENCES)}")
    if depth not in ("pred", "gt"):
        raise UserError(f"depth must be 'pred' or 'gt', got {depth!r}")
    if save_images not in ("primary", "all", "none"):
        raise UserError(f"save_images must be primary, all or none, got {save_images!r}")
    if depth == "pred" and depth_model is None and (pose_models or "oracle" in references):
        raise UserError("depth=pred needs depth_ckpt=<RsDepthNet checkpoint> (or use depth=gt)")
    methods = [*pose_models, *references]
    if not methods:
        raise UserError("nothing to evaluate: give a pose checkpoint or a reference method")
    return methods


def evaluate_sequence(
    seq: ProcessedSequence,
    out_dir: str | Path,
    pose_models: Mapping[str, LoadedModel] | None = None,
    depth_model: LoadedModel | None = None,
    references: Sequence[str] = REFERENCES,
    depth: str = "pred",
    batch_size: int = 8,
    device: str | torch.device = "cpu",
    save_images: str = "primary",
    row_delay_s: float | None = None,
    cache_dir: str | Path | None = None,
    progress: bool = True,
    imu_windows: Mapping[str, np.ndarray] | None = None,
) -> SequenceRun:
    """Run the pipeline on every frame of one processed sequence.

    Args:
        seq: the processed sequence.
        out_dir: run folder; corrected images go to ``corrected/seqNN/<method>/<i>.png``.
        pose_models: method name -> pose model (first = primary method); may be empty.
        depth_model: RsDepthNet, required unless ``depth="gt"``.
        references: any of ``"gyro"``, ``"oracle"``.
        depth: ``"pred"`` (RsDepthNet) or ``"gt"`` (ground-truth depth: isolates the poses).
        batch_size: frames per batch.
        device: torch device of the networks and the geometry.
        save_images: ``"primary"`` (the first method's corrected images), ``"all"`` or ``"none"``.
        row_delay_s: seconds between processed rows (gyro, gyro-prior networks); default the
            sequence's own (``ProcessedSequence.row_delay_s``).
        cache_dir: where the sequence's pack files go (default beside the data).
        progress: show a progress bar.
        imu_windows: pose method name -> its ``(n, K, 7)`` IMU window of every frame of ``seq``
            (an ImuWindowPoseNet's, ``src.data.imu_window.sequence_imu_windows``).

    Returns:
        The :class:`SequenceRun`.
    """
    pose_models = dict(pose_models or {})
    windows = dict(imu_windows or {})
    methods = _methods(pose_models, depth_model, references, depth, save_images)
    dev = torch.device(device)
    dt = seq.row_delay_s if row_delay_s is None else float(row_delay_s)
    loader = DataLoader(_frames_dataset(seq, cache_dir), batch_size=batch_size, shuffle=False)
    out = Path(out_dir)
    timer = StageTimer(dev)
    n = seq.n_frames
    epe = {m: np.full(n, np.nan) for m in methods}
    cov = {m: np.full(n, np.nan) for m in methods}
    epe_in = np.full(n, np.nan)
    quality = {k: np.full(n, np.nan) for k in ("psnr_input", "ssim_input", "psnr", "ssim")}
    to_save = methods[:1] if save_images == "primary" else methods if save_images == "all" else []
    written: list[Path] = []
    bar = tqdm(total=n, desc=f"eval seq{seq.seq_id:02d}", disable=not progress, leave=False)
    with torch.inference_mode():
        for b, batch in enumerate(loader):
            timer.enabled = b > 0 or len(loader) == 1
            frames = batch["frame"].numpy()
            B = len(frames)
            image = batch["image"].to(dev)
            k = batch["intrinsics"].to(dev)
            lut = batch["lut"][0].long().to(dev)
            nan = torch.tensor(math.nan, device=dev)
            flow_gt = torch.where(batch["flow_mask"][..., None].to(dev), batch["flow"].to(dev), nan)
            depth_gt = torch.where(batch["depth_mask"].to(dev), batch["depth"].to(dev), nan)
            depth_pred = None
            if depth_model is not None:
                with timer("depth_net", B):
                    depth_pred = depth_model.module(image, k)
            depth_used = depth_gt if depth == "gt" else depth_pred
            flows: dict[str, torch.Tensor] = {}
            for name, pm in pose_models.items():
                imu = select_imu(batch["imu"].to(dev), pm.sensors)
                extra = {}
                if name in windows:  # the IMU around each frame (ImuWindowPoseNet)
                    extra["imu_window"] = torch.from_numpy(windows[name][frames]).to(dev)
                with timer(f"{name}/pose_net", B):
                    pred = pm.module(image, imu, torch.full((B,), dt, device=dev), **extra)
                with timer(f"{name}/projection", B):
                    flows[name] = rs_to_gs_flow(depth_used, pred / POSE_SCALE, k, lut)
            if "gyro" in references:
                with timer("gyro", B):
                    flows["gyro"] = gyro_flow(batch["imu"][..., :3].to(dev), dt, k, lut)
            if "oracle" in references:
                with timer("oracle", B):
                    flows["oracle"] = rs_to_gs_flow(depth_used, batch["row_poses"].to(dev), k, lut)
            zero = torch.zeros_like(flow_gt)
            epe_in[frames] = epe_per_image(zero, flow_gt)[0].cpu().numpy()
            for m in methods:
                e, c = epe_per_image(flows[m], flow_gt)
                epe[m][frames], cov[m][frames] = e.cpu().numpy(), c.cpu().numpy()
            rs_u8 = (image[:, 0] * 255).round().to(torch.uint8)
            gs_u8 = (batch["image_gs"][:, 0].to(dev) * 255).round().to(torch.uint8)
            q_in = image_quality(rs_u8, gs_u8)
            quality["psnr_input"][frames], quality["ssim_input"][frames] = q_in
            for i, m in enumerate(to_save or methods[:1]):
                if i == 0:
                    with timer("correction", B):
                        corrected = correct_image(rs_u8, flows[m])
                    q = image_quality(corrected, gs_u8)
                    quality["psnr"][frames], quality["ssim"][frames] = q
                else:
                    corrected = correct_image(rs_u8, flows[m])
                if m in to_save:
                    folder = out / "corrected" / f"seq{seq.seq_id:02d}" / m
                    for j, f in enumerate(frames):
                        written.append(
                            save_png(corrected_path(folder, f), corrected[j].cpu().numpy())
                        )
            bar.update(B)
    bar.close()
    scores = SequenceScores(seq_id=seq.seq_id, input_epe=epe_in, epe=epe, coverage=cov)
    return SequenceRun(scores=scores, quality=quality, timer=timer, images=written)
