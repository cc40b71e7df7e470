"""``score=true``: how good the corrected frames of a simulated recording are, from its truth.

Only for recordings of ``python -m src.simulate`` (their ``<sequence>/sim/`` folder); the
correction itself never reads it, and the score never reads the user's calibration: the truth
comes from ``sim/`` alone (the simulator's camera, row delay, frame times and poses; the IMU and
its time offset play no part in it), so a wrong calibration cannot improve its own score. Per
corrected frame (identified in ``sim/meta.json`` by its input stamp):

- the true global-shutter image of the output pinhole camera at the corrected frame's stated
  time (its name, the reference row's capture time): the simulator renders its raw camera at
  that instant's pose and the image is resampled to the output camera through the simulator's
  own lens model (``src.sim.truth.truth_gs1_image``);
- the true RS -> GS flow of every output pixel (``src.sim.truth.truth_frame``): its ray, read at
  its raw row's true capture time (the simulator's frame time and row delay), is cast into the
  simulated scene and the hit point projected into the output camera at that stated time;
- PSNR and SSIM (``torchmetrics``, range [0, 1]) of the RS input and of the corrected frame
  against the true image, and the EPE of a zero flow (``epe_input``) and of the method's flow
  (``epe_corrected``), over the output pixels both the recording's and the simulator's view of
  the raw image cover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torchmetrics.functional.image import structural_similarity_index_measure

from src.data.undistort import Undistortion, build_undistortion
from src.formats.recording import Recording, RecordingError, camera_from_calib
from src.inference.stream import FrameResult
from src.sim.renderer import Renderer
from src.sim.truth import SimTruth, truth_frame, truth_gs1_image

__all__ = ["SCORE_KEYS", "TruthScorer"]

# a recording's frame stamp matches the simulator's within this (ns; text formats round)
_STAMP_TOL_NS = 1000

SCORE_KEYS = (
    "psnr_input",
    "psnr_corrected",
    "ssim_input",
    "ssim_corrected",
    "epe_input",
    "epe_corrected",
)


def _truth_camera(rec: Recording, meta: dict[str, Any]) -> str:
    if rec.format == "euroc":
        cams = meta.get("euroc_cameras") or {}
        if rec.camera_name not in cams:
            raise RecordingError(
                f"{rec.truth / 'meta.json'}: no simulated camera for EuRoC camera "
                f"{rec.camera_name!r} (euroc_cameras: {cams})"
            )
        return str(cams[rec.camera_name])
    return "cam1"


@dataclass(frozen=True)
class _TrueOutputCamera:
    """The output pinhole camera resampled from the simulator's own raw camera: the
    ``src.sim.truth.RectifiedCam1`` of :func:`~src.sim.truth.truth_frame` (no rotation)."""

    undist: Undistortion

    @property
    def size(self) -> tuple[int, int]:
        return self.undist.size

    @property
    def intrinsics(self) -> np.ndarray:
        return self.undist.intrinsics

    @property
    def R_rect_cam1(self) -> np.ndarray:
        return np.eye(3)

    @property
    def raw_row_cam1(self) -> np.ndarray:
        return self.undist.raw_row

    def rectify(self, image: np.ndarray, cam: int) -> np.ndarray:
        return self.undist.apply(image)


def masked_psnr_ssim(pred: np.ndarray, target: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """PSNR (dB) and SSIM of two ``(H, W)`` uint8 images over the pixels of ``mask`` (the SSIM
    map of torchmetrics averaged over the mask)."""
    p = torch.from_numpy(pred).double()[None, None] / 255.0
    t = torch.from_numpy(target).double()[None, None] / 255.0
    m = torch.from_numpy(mask)[None, None]
    mse = float(((p - t) ** 2)[m].mean())
    psnr = 10.0 * math.log10(1.0 / mse) if mse > 0 else math.inf
    _, full = structural_similarity_index_measure(
        p.float(), t.float(), data_range=1.0, return_full_image=True
    )
    return psnr, float(full[m].mean())


class TruthScorer:
    """Scores every corrected frame against the truth of ``rec`` (a callback of the stream).

    Args:
        rec: a simulated recording (``rec.truth`` set); only its truth folder, its layout's
            camera name and its frame stamps (to find each frame in the truth) are used.
        undist: the resampling used by the correction (its output camera and valid pixels).
    """

    def __init__(self, rec: Recording, undist: Undistortion) -> None:
        if rec.truth is None:
            raise RecordingError(
                f"score=true: {rec.root} holds no simulator truth (sim/meta.json); only a "
                "recording of python -m src.simulate can be scored"
            )
        self.truth = SimTruth.load(rec.truth.parent)
        meta = self.truth.meta  # sim/meta.json, read by SimTruth.load
        cam = _truth_camera(rec, meta)
        if cam != "cam1":
            raise RecordingError(
                f"{rec.truth}: score=true scores the rolling-shutter cam1, the recording's "
                f"camera is the simulated {cam}"
            )
        calib = self.truth.rig.cam1
        true_cam = camera_from_calib(
            calib, self.truth.row_delay_s, rec.truth / "rig.json", "the simulator's truth"
        )
        self.camera = _TrueOutputCamera(
            build_undistortion(true_cam, undist.size, undist.intrinsics)
        )
        supersample = bool((meta.get("settings") or {}).get("supersample_edges", True))
        self.renderer = Renderer(self.truth.scene, self.truth.texture_bank(), calib, supersample)
        self.mask = undist.valid & self.camera.undist.valid
        self.frames: list[dict[str, Any]] = []

    def sim_frame_ns(self, frame: FrameResult) -> int:
        """The simulator's time of ``frame`` (its stamp found in ``sim/meta.json``)."""
        ns = self.truth.frame_ns
        j = int(np.argmin(np.abs(ns - np.int64(frame.stamp_ns))))
        if abs(int(ns[j]) - frame.stamp_ns) > _STAMP_TOL_NS:
            raise RecordingError(
                f"score=true: frame stamp {frame.stamp_ns} is not a frame of the simulation "
                f"({len(ns)} frames in sim/meta.json): the "
                "recording is not the simulator's"
            )
        return int(ns[j])

    def true_flow(self, frame: FrameResult) -> np.ndarray:
        """``(H, W, 2)`` true RS -> GS flow of the output pixels (module docstring)."""
        return truth_frame(self.truth, self.camera, self.sim_frame_ns(frame), frame.out_ns)[1]

    def true_image(self, frame: FrameResult) -> np.ndarray:
        """The true GS image of the output camera at the frame's stated (reference-row) time."""
        sim_ns = self.sim_frame_ns(frame)
        return truth_gs1_image(self.truth, self.camera, self.renderer, sim_ns, frame.out_ns)

    def __call__(self, frame: FrameResult) -> None:
        gs = self.true_image(frame)
        flow = self.true_flow(frame)
        ok = self.mask & np.isfinite(flow).all(-1)
        err = np.linalg.norm(frame.flow - flow, axis=-1)
        psnr_in, ssim_in = masked_psnr_ssim(frame.rs, gs, self.mask)
        psnr_out, ssim_out = masked_psnr_ssim(frame.corrected, gs, self.mask)
        self.frames.append(
            {
                "out_ns": frame.out_ns,
                "psnr_input": psnr_in,
                "psnr_corrected": psnr_out,
                "ssim_input": ssim_in,
                "ssim_corrected": ssim_out,
                "epe_input": float(np.linalg.norm(flow, axis=-1)[ok].mean()),
                "epe_corrected": float(np.nanmean(err[ok])),
            }
        )

    def summary(self) -> dict[str, float]:
        """Means over the scored frames of every :data:`SCORE_KEYS` entry (and ``frames``)."""
        out: dict[str, float] = {"frames": len(self.frames)}
        for key in SCORE_KEYS:
            values = [f[key] for f in self.frames]
            out[key] = float(np.mean(values)) if values else math.nan
        return out
