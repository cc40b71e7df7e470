"""``score=true``: how good the corrected frames of a simulated recording are, from its truth.

Only for recordings of ``python -m src.simulate`` (their ``<sequence>/sim/`` folder); the
correction itself never reads it. Per corrected frame:

- the true global-shutter image of the output camera at the reference row's capture time: the
  simulator renders its raw (fisheye) camera at that instant's pose and the image goes through
  the same resampling as the RS input (``src.data.undistort``), so input, corrected and true
  image differ only by the rolling shutter and its correction;
- the true RS -> GS flow of every output pixel: its ray at its own capture time (the raw row it
  reads) is cast into the simulated scene and the hit point projected into the output camera at
  the reference time;
- PSNR and SSIM (``torchmetrics``, range [0, 1]) of the RS input and of the corrected frame
  against the true image, and the EPE of a zero flow (``epe_input``) and of the method's flow
  (``epe_corrected``), all over the output pixels the raw view covers.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from torchmetrics.functional.image import structural_similarity_index_measure

from src.data.undistort import Undistortion
from src.formats.recording import Recording, RecordingError
from src.geometry import pixel_grid
from src.inference.stream import FrameResult
from src.sim.renderer import Renderer
from src.sim.textures import texture_bank
from src.sim.truth import SimTruth

__all__ = ["SCORE_KEYS", "TruthScorer"]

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
    """Scores every corrected frame against the truth of ``rec`` (a callback of the pipeline).

    Args:
        rec: a simulated recording (``rec.truth`` set).
        undist: the resampling used by the correction.
        ref_ns: the pipeline plan's time origin (``FrameResult.row0_s`` is relative to it).
    """

    def __init__(self, rec: Recording, undist: Undistortion, ref_ns: int) -> None:
        if rec.truth is None:
            raise RecordingError(
                f"score=true: {rec.root} holds no simulator truth (sim/meta.json); only a "
                "recording of python -m src.simulate can be scored"
            )
        self.truth = SimTruth.load(rec.root)
        meta = self.truth.meta  # sim/meta.json, read by SimTruth.load
        self.cam = _truth_camera(rec, meta)
        calib = getattr(self.truth.rig, self.cam)
        if tuple(calib.resolution) != tuple(rec.camera.resolution):
            raise RecordingError(
                f"{rec.truth}: the simulated {self.cam} is {calib.resolution}, the recording's "
                f"camera {rec.camera.resolution}"
            )
        supersample = bool((meta.get("settings") or {}).get("supersample_edges", True))
        self.renderer = Renderer(self.truth.scene, texture_bank(), calib, supersample)
        self.undist = undist
        self.ref_ns = int(ref_ns)
        self.mask = undist.valid
        w, h = undist.size
        k = undist.intrinsics
        grid = pixel_grid(h, w, dtype=torch.float64).reshape(-1, 2)
        rays = torch.stack(
            [(grid[:, 0] - k[2]) / k[0], (grid[:, 1] - k[3]) / k[1], torch.ones(h * w)], -1
        )
        self.grid = grid.numpy()
        rays = rays.double()
        self.unit = rays / rays.norm(dim=-1, keepdim=True)  # unit rays of the output pixels
        self.raw_row = torch.from_numpy(undist.raw_row.reshape(-1))
        self.frames: list[dict[str, Any]] = []

    def true_flow(self, frame: FrameResult) -> np.ndarray:
        """``(H, W, 2)`` true RS -> GS flow of the output pixels (module docstring)."""
        truth = self.truth
        # the true capture time of each pixel: the simulator's own row delay and readout
        # direction, not the (maybe wrong) calibration the correction used
        tau_px = truth.pixel_tau(frame.stamp_ns, self.raw_row)  # (H*W,)
        uniq, inv = torch.unique(tau_px, return_inverse=True)
        T = truth.pose_tau(self.cam, uniq)[inv]  # (N, 4, 4) T_world_cam at each pixel's time
        dirs = (T[:, :3, :3] @ self.unit[:, :, None])[:, :, 0]
        origins = T[:, :3, 3].contiguous()
        dist, _, _ = truth.scene.cast(origins, dirs)
        X = origins + dist[:, None] * dirs
        T_ref = truth.pose_tau(self.cam, truth.tau(np.int64(frame.out_ns)))[0]
        X_ref = (X - T_ref[:3, 3]) @ T_ref[:3, :3]  # R^T (X - o)
        k = self.undist.intrinsics
        uv = torch.stack(
            [k[0] * X_ref[:, 0] / X_ref[:, 2] + k[2], k[1] * X_ref[:, 1] / X_ref[:, 2] + k[3]], -1
        )
        w, h = self.undist.size
        return (uv.numpy() - self.grid).reshape(h, w, 2)

    def true_image(self, frame: FrameResult) -> np.ndarray:
        """The true GS image of the output camera at the frame's reference-row time."""
        T = self.truth.pose_tau(self.cam, self.truth.tau(np.int64(frame.out_ns)))[0]
        raw = self.renderer.render(T[:3, :3], T[:3, 3])
        return self.undist.apply(raw)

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
