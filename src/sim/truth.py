"""Ground truth of a simulated sequence: ``SimTruth.load(seq_dir)`` reads ``seq_dir/sim/``.

``seq_dir/sim/`` holds ``meta.json`` (settings, frame times, row delay), ``rig.json`` (both
cameras), ``scene.json`` (the primitives), ``trajectory.json`` (the continuous ``T_world_imu``:
sinusoids, or a replayed gyroscope's exact integral), ``biases.csv`` (true IMU biases at the IMU
sample times) and, for a scene textured with photographs (``photos=``), ``textures/<i>.png``
(the textures, in ``meta.json``'s ``textures`` order). The writer renders every image
through this same object, so truth and images agree by construction.

Conventions
- Time arguments ``t``: integer arrays are nanoseconds (the clock of the file names, exact);
  float arrays are seconds on the same clock (``ns * 1e-9``). Scalars are accepted.
- ``T_world_imu`` maps IMU-frame points into the world; ``T_world_cam = T_world_imu @
  inv(T_cam_imu)`` (camera frame: x right, y down, z forward). World z is up, gravity
  ``(0, 0, -9.81)``.
- cam1 raw row ``r`` of frame ``i`` is read at ``frame_ns[i] * 1e-9 + r * row_delay_s``
  (:func:`src.formats.sensor.row_time_s`), or at ``frame_ns[i] * 1e-9 + (H - 1 - r) *
  row_delay_s`` when ``meta.json`` says ``readout_direction: bottom_to_top``;
  cam0 is exposed at ``frame_ns[i]``.
- Returned arrays are float64 numpy.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np
import torch

from src.formats.sensor import CameraCalib, RigCalib, row_time_s
from src.formats.textio import read_table
from src.geometry import (
    lens_project,
    pinhole_project,
    pinhole_unproject,
    pixel_grid,
    se3_inverse,
    transform_points,
)
from src.sim.renderer import Renderer, camera_rays
from src.sim.scene import Scene
from src.sim.textures import TextureBank, photo_bank, texture_bank
from src.sim.trajectory import SinusoidTrajectory, trajectory_from_dict
from src.utils.errors import InputNotFoundError

__all__ = [
    "RectifiedCam1",
    "SimTruth",
    "rig_from_dict",
    "rig_to_dict",
    "truth_frame",
    "truth_gs1_image",
]

CAMS = ("cam0", "cam1")


def rig_to_dict(rig: RigCalib) -> dict:
    """JSON-ready rig (full float precision)."""
    out = {"T_cn_cnm1": rig.T_cn_cnm1.tolist()}
    for name in CAMS:
        cam: CameraCalib = getattr(rig, name)
        out[name] = {
            "intrinsics": cam.intrinsics.tolist(),
            "distortion": cam.distortion.tolist(),
            "resolution": list(cam.resolution),
            "T_cam_imu": cam.T_cam_imu.tolist(),
        }
        if cam.distortion_model != "equidistant":  # written when not the TUM rig's fisheye
            out[name]["distortion_model"] = cam.distortion_model
    return out


def rig_from_dict(d: dict) -> RigCalib:
    """Inverse of ``rig_to_dict``."""
    cams = {
        name: CameraCalib(
            intrinsics=np.asarray(d[name]["intrinsics"], dtype=np.float64),
            distortion=np.asarray(d[name]["distortion"], dtype=np.float64),
            resolution=tuple(int(x) for x in d[name]["resolution"]),
            T_cam_imu=np.asarray(d[name]["T_cam_imu"], dtype=np.float64),
            distortion_model=str(d[name].get("distortion_model", "equidistant")),
        )
        for name in CAMS
    }
    return RigCalib(T_cn_cnm1=np.asarray(d["T_cn_cnm1"], dtype=np.float64), **cams)


class SimTruth:
    """Exact scene, trajectory, biases and rig of one simulated sequence.

    Attributes:
        scene: the ``Scene``. trajectory: the ``SinusoidTrajectory`` of the IMU body.
        rig: ``RigCalib`` (cam0 global shutter, cam1 rolling shutter).
        row_delay_s: seconds per raw cam1 row. frame_ns: ``(N,)`` int64 frame times.
        bias_ns: ``(M,)`` int64; bias_gyro, bias_acc: ``(M, 3)`` true biases at the IMU samples.
        meta: the contents of ``meta.json``.
        textures: the photo textures of the scene, or None (the built-in bank).
    """

    def __init__(
        self,
        scene: Scene,
        trajectory: SinusoidTrajectory,
        rig: RigCalib,
        row_delay_s: float,
        frame_ns: np.ndarray,
        bias_ns: np.ndarray | None = None,
        bias_gyro: np.ndarray | None = None,
        bias_acc: np.ndarray | None = None,
        meta: dict | None = None,
        textures: TextureBank | None = None,
    ):
        self.scene, self.trajectory, self.rig = scene, trajectory, rig
        self.textures = textures
        self.row_delay_s = float(row_delay_s)
        self.frame_ns = np.asarray(frame_ns, dtype=np.int64)
        self.bias_ns, self.bias_gyro, self.bias_acc = bias_ns, bias_gyro, bias_acc
        self.meta = dict(meta or {})
        self.readout_direction = str(self.meta.get("readout_direction", "top_to_bottom"))
        if trajectory.t0_ns % 1_000_000_000:
            raise ValueError("trajectory t0_ns must be a whole second (exact float seconds)")
        self._t0_s = float(trajectory.t0_ns // 1_000_000_000)

    # ---- persistence ---------------------------------------------------------------------
    @classmethod
    def load(cls, seq_dir: str | Path) -> SimTruth:
        """Read ``seq_dir/sim/`` (``seq_dir`` = ``dataset-seqN`` or a WHU-style sequence folder).

        Raises:
            FileNotFoundError: ``sim/`` or one of its files is missing.
        """
        sim = Path(seq_dir) / "sim"
        files = {n: sim / n for n in ("meta.json", "rig.json", "scene.json", "trajectory.json")}
        for path in [*files.values(), sim / "biases.csv"]:
            if not path.is_file():
                raise InputNotFoundError(f"{path}: file not found (not a simulated sequence?)")
        doc = {n: json.loads(p.read_text(encoding="utf-8")) for n, p in files.items()}
        bias = read_table(sim / "biases.csv", 7, delimiter=",")
        meta = doc["meta.json"]
        textures = None
        if meta.get("textures"):
            images = []
            for i in range(len(meta["textures"])):
                path = sim / "textures" / f"{i}.png"
                img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
                if img is None:
                    raise InputNotFoundError(f"{path}: texture missing or unreadable")
                images.append(img)
            textures = photo_bank(images, list(meta["textures"]))
        return cls(
            scene=Scene.from_dict(doc["scene.json"]),
            trajectory=trajectory_from_dict(doc["trajectory.json"]),
            rig=rig_from_dict(doc["rig.json"]),
            row_delay_s=meta["row_delay_s"],
            frame_ns=np.asarray(meta["frame_ns"], dtype=np.int64),
            bias_ns=bias.ns,
            bias_gyro=bias.values[:, 0:3],
            bias_acc=bias.values[:, 3:6],
            meta=meta,
            textures=textures,
        )

    def texture_bank(self) -> TextureBank:
        """The textures the scene's faces index: the photographs, or the built-in bank."""
        return self.textures if self.textures is not None else texture_bank()

    # ---- time ----------------------------------------------------------------------------
    def tau(self, t) -> torch.Tensor:
        """``t`` (int ns or float s, see module doc) -> ``(N,)`` float64 seconds since ``t0``."""
        arr = np.atleast_1d(np.asarray(t))
        if np.issubdtype(arr.dtype, np.integer):
            rel = (arr.astype(np.int64) - self.trajectory.t0_ns).astype(np.float64) * 1e-9
        elif np.issubdtype(arr.dtype, np.floating):
            rel = arr.astype(np.float64) - self._t0_s
        else:
            raise TypeError(f"t must be int ns or float seconds, got dtype {arr.dtype}")
        return torch.from_numpy(rel.reshape(-1))

    def row_tau(self, frame_ns: int) -> torch.Tensor:
        """``(H,)`` seconds since ``t0`` at which each raw cam1 row of a frame is read."""
        h = self.rig.cam1.resolution[1]
        t = (int(frame_ns) - self.trajectory.t0_ns) * 1e-9
        rows = torch.arange(h, dtype=torch.float64)
        return row_time_s(t, rows, self.row_delay_s, self.readout_direction, h)

    def pixel_tau(self, frame_ns: int, raw_row) -> torch.Tensor:
        """Seconds since ``t0`` at which (fractional) raw cam1 rows ``raw_row`` of a frame are
        read (the readout direction of ``meta.json`` honoured)."""
        h = self.rig.cam1.resolution[1]
        t = (int(frame_ns) - self.trajectory.t0_ns) * 1e-9
        rows = torch.as_tensor(raw_row, dtype=torch.float64)
        return row_time_s(t, rows, self.row_delay_s, self.readout_direction, h)

    def row_times(self, frame_ns: int) -> np.ndarray:
        """``(H,)`` absolute seconds of each raw cam1 row of the frame starting at ``frame_ns``."""
        return self.row_tau(frame_ns).numpy() + self._t0_s

    # ---- motion --------------------------------------------------------------------------
    def _T_cam_imu(self, cam: str) -> torch.Tensor:
        if cam not in CAMS:
            raise ValueError(f"cam must be one of {CAMS}, got {cam!r}")
        return torch.from_numpy(getattr(self.rig, cam).T_cam_imu)

    def pose_tau(self, cam: str | None, tau: torch.Tensor) -> torch.Tensor:
        """``(N,)`` seconds since t0 -> ``(N, 4, 4)`` ``T_world_imu`` (``cam=None``) or
        ``T_world_cam``."""
        T = self.trajectory.pose(tau)
        if cam is None:
            return T
        return T @ se3_inverse(self._T_cam_imu(cam))

    def T_world_imu(self, t) -> np.ndarray:
        """``(N,)`` times -> ``(N, 4, 4)`` pose of the IMU body."""
        return self.pose_tau(None, self.tau(t)).numpy()

    def T_world_cam(self, cam: str, t) -> np.ndarray:
        """``cam`` in ``{"cam0", "cam1"}``, ``(N,)`` times -> ``(N, 4, 4)`` ``T_world_cam``."""
        return self.pose_tau(cam, self.tau(t)).numpy()

    def angular_velocity(self, t) -> np.ndarray:
        """``(N, 3)`` true body angular rate in the IMU frame (rad/s): a noise-free gyro."""
        return self.trajectory.angular_velocity(self.tau(t)).numpy()

    def specific_force(self, t) -> np.ndarray:
        """``(N, 3)`` ``R^T (a - g)`` in the IMU frame (m/s^2): a noise-free accelerometer."""
        return self.trajectory.specific_force(self.tau(t)).numpy()

    def velocity(self, t) -> np.ndarray:
        """``(N, 3)`` IMU velocity in the world (m/s)."""
        return self.trajectory.velocity(self.tau(t)).numpy()

    def acceleration(self, t) -> np.ndarray:
        """``(N, 3)`` IMU acceleration in the world (m/s^2, gravity not included)."""
        return self.trajectory.acceleration(self.tau(t)).numpy()

    def bias(self, t) -> tuple[np.ndarray, np.ndarray]:
        """True ``(gyro (N, 3), acc (N, 3))`` biases, linear between IMU samples."""
        if self.bias_ns is None:
            raise ValueError("this SimTruth has no biases (not loaded from a recording)")
        x = self.tau(t).numpy()
        xs = (self.bias_ns - self.trajectory.t0_ns).astype(np.float64) * 1e-9
        g = np.stack([np.interp(x, xs, self.bias_gyro[:, i]) for i in range(3)], -1)
        a = np.stack([np.interp(x, xs, self.bias_acc[:, i]) for i in range(3)], -1)
        return g, a

    # ---- geometry of the scene -----------------------------------------------------------
    def cast(self, origins_world, dirs_world) -> np.ndarray:
        """Distance along each ray to the first surface (float64, analytic).

        Args:
            origins_world: ``(N, 3)`` or ``(3,)`` ray origins in the world (inside the room).
            dirs_world: ``(N, 3)`` directions (any length; normalised here).

        Returns:
            ``(N,)`` Euclidean distance from the origin to the hit point.
        """
        o = torch.as_tensor(np.asarray(origins_world, dtype=np.float64))
        d = torch.as_tensor(np.asarray(dirs_world, dtype=np.float64)).reshape(-1, 3)
        d = d / d.norm(dim=-1, keepdim=True)
        t, _, _ = self.scene.cast(o, d)
        return t.numpy()

    def depth_cam(self, cam: str, t, rays_cam) -> np.ndarray:
        """Exact z-depth of rays given in the camera frame at per-ray times.

        Args:
            cam: ``"cam0"`` or ``"cam1"``.
            t: ``(N,)`` time of each ray (int ns or float s), or a scalar for all.
            rays_cam: ``(N, 3)`` ray directions in that camera's frame at that time (z > 0).

        Returns:
            ``(N,)`` z-coordinate, in that camera frame, of the first surface point on the ray.
        """
        rays = torch.as_tensor(np.asarray(rays_cam, dtype=np.float64)).reshape(-1, 3)
        n = rays.shape[0]
        tau = self.tau(t)
        if tau.numel() == 1:
            tau = tau.expand(n)
        if tau.numel() != n:
            raise ValueError(f"depth_cam: t must have {n} entries (one per ray), got {tau.numel()}")
        uniq, inv = torch.unique(tau, return_inverse=True)
        T = self.pose_tau(cam, uniq)[inv]  # (N, 4, 4)
        unit = rays / rays.norm(dim=-1, keepdim=True)
        dirs = (T[:, :3, :3] @ unit[:, :, None])[:, :, 0]
        dist, _, _ = self.scene.cast(T[:, :3, 3].contiguous(), dirs)
        return (dist * unit[:, 2]).numpy()

    def rs_gs1_flow(self, frame_ns: int, uv) -> np.ndarray:
        """True displacement of raw cam1 pixels from the RS image to GS1 (raw pixel units).

        GS1 is a global-shutter image of cam1 at its first row's pose; both through cam1's
        lens (``rig.cam1.distortion_model``). Pixel ``(u, v)`` is read at row ``round(v)``'s time.

        Args:
            frame_ns: the frame.
            uv: ``(N, 2)`` raw cam1 pixels.

        Returns:
            ``(N, 2)`` ``uv_gs1 - uv``.
        """
        uv = torch.as_tensor(np.asarray(uv, dtype=np.float64)).reshape(-1, 2)
        cam = self.rig.cam1
        rows = uv[:, 1].round().long().clamp(0, cam.resolution[1] - 1)
        tau_rows = self.row_tau(frame_ns)
        uniq, inv = torch.unique(rows, return_inverse=True)
        T = self.pose_tau("cam1", tau_rows[uniq])[inv]  # (N, 4, 4) T_world_cam(row)
        rays = camera_rays(cam, uv)
        dirs = (T[:, :3, :3] @ rays[:, :, None])[:, :, 0]
        origins = T[:, :3, 3].contiguous()
        dist, _, _ = self.scene.cast(origins, dirs)
        X_world = origins + dist[:, None] * dirs
        T0 = self.pose_tau("cam1", tau_rows[:1])[0]
        X_gs = transform_points(se3_inverse(T0), X_world)
        k = torch.from_numpy(cam.intrinsics)
        D = torch.from_numpy(cam.distortion)
        return (lens_project(X_gs, k, cam.distortion_model, D) - uv).numpy()

    def input_epe(self, frames=None, stride: int = 4, width: int = 320) -> float:
        """The "input" EPE of the paper: mean ``|RS -> GS1 flow|`` at ``width``-pixel scale.

        For each frame, the true flow of raw cam1 pixels on a grid (every ``stride`` pixels at the
        ``width`` scale) is scaled by ``width / W_raw`` and averaged; the result is the mean over
        frames. (Raw pixels of the lens, not rectified ones: close to the processed EPE, as the
        distortion is mild.)

        Args:
            frames: frame indices (default all).
            stride: grid step in ``width``-scale pixels.
            width: the processed width the EPE is expressed at (paper: 320).
        """
        w_raw, h_raw = self.rig.cam1.resolution
        s = w_raw / width
        us = torch.arange(0.0, w_raw, stride * s, dtype=torch.float64)
        vs = torch.arange(0.0, h_raw, stride * s, dtype=torch.float64)
        uv = torch.stack(torch.meshgrid(us, vs, indexing="xy"), -1).reshape(-1, 2).numpy()
        idx = range(len(self.frame_ns)) if frames is None else frames
        per_frame = [
            np.nanmean(np.linalg.norm(self.rs_gs1_flow(int(self.frame_ns[i]), uv), axis=-1)) / s
            for i in idx
        ]
        return float(np.mean(per_frame))


# ------------------------------------------------------------------ truth of processed frames
_ROW_STEPS = 16


class RectifiedCam1(Protocol):
    """What the truth helpers need of a rectification of cam1 (the stereo rectification of
    ``src.data.rectify`` or the WHU undistortion of ``src.data.whu.convert``)."""

    size: tuple[int, int]
    R_rect_cam1: np.ndarray
    raw_row_cam1: np.ndarray

    @property
    def intrinsics(self) -> np.ndarray: ...

    def rectify(self, image: np.ndarray, cam: int) -> np.ndarray: ...


def truth_frame(
    truth: SimTruth, rect: RectifiedCam1, frame_ns: int, ref_ns: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Exact z-depth and RS -> GS flow of every rectified cam1 pixel of one frame.

    The ray ``R_rect^T K^-1 [u, v, 1]`` of pixel ``(u, v)`` is cast into the scene from the true
    cam1 pose at the pixel's exact raw-row time (``t_frame + raw_row * row_delay``, bottom-to-top
    ``t_frame + (H - 1 - raw_row) * row_delay``: :func:`src.formats.sensor.row_time_s`; the
    unrounded raw row of the rectification map, on a 1/16-row grid: < 2 us); the hit point
    projected into the rectified cam1 at the reference time (the frame time: GS1) gives the flow.
    No optical flow, spline or LUT rounding is involved.

    Args:
        truth: the sequence's truth.
        rect: the rectification (or undistortion) the frames were resampled with.
        frame_ns: the frame's time (first row), a time of ``truth.frame_ns``.
        ref_ns: the time of the global-shutter image the flow points to (None: ``frame_ns``,
            GS1); e.g. the capture time of a corrected frame's reference row.

    Returns:
        ``(depth (H, W), flow (H, W, 2))`` float64 in the rectified cam1 frame.
    """
    w, h = rect.size
    k = torch.from_numpy(rect.intrinsics)
    grid = pixel_grid(h, w, dtype=torch.float64)
    ray_rect = pinhole_unproject(grid, torch.ones(h, w, dtype=torch.float64), k)  # z = 1
    R = torch.from_numpy(rect.R_rect_cam1)
    ray_cam = (ray_rect @ R).reshape(-1, 3)  # R^T applied to each ray
    # evaluate the poses once per distinct time
    rows = np.round(rect.raw_row_cam1.reshape(-1) * _ROW_STEPS) / _ROW_STEPS
    h_raw = truth.rig.cam1.resolution[1]
    t = row_time_s(int(frame_ns) * 1e-9, rows, truth.row_delay_s, truth.readout_direction, h_raw)
    z_cam = torch.from_numpy(truth.depth_cam("cam1", t, ray_cam.numpy()))
    depth = z_cam / ray_cam[:, 2]  # z in the rectified frame (ray_rect has unit z)
    X_cam = ray_cam * (z_cam / ray_cam[:, 2])[:, None]
    uniq, inv = np.unique(t, return_inverse=True)
    T_pix = torch.from_numpy(truth.T_world_cam("cam1", uniq))[torch.from_numpy(inv.reshape(-1))]
    X_world = transform_points(T_pix, X_cam[:, None, :])[:, 0]
    t_ref = int(frame_ns if ref_ns is None else ref_ns)
    T0 = torch.from_numpy(truth.T_world_cam("cam1", np.array([t_ref]))[0])
    X_gs = transform_points(torch.linalg.inv(T0), X_world) @ R.T
    uv = pinhole_project(X_gs, k)
    flow = uv.reshape(h, w, 2) - grid
    return depth.reshape(h, w).numpy(), flow.numpy()


def truth_gs1_image(
    truth: SimTruth,
    rect: RectifiedCam1,
    renderer: Renderer,
    frame_ns: int,
    ref_ns: int | None = None,
) -> np.ndarray:
    """The true GS1 image: a global-shutter cam1 render at the frame time (or at ``ref_ns``),
    rectified.

    Args:
        renderer: a :class:`~src.sim.renderer.Renderer` of ``truth``'s scene through cam1.
        ref_ns: the render's time (None: ``frame_ns``), as in :func:`truth_frame`.
    """
    t_ref = int(frame_ns if ref_ns is None else ref_ns)
    T0 = truth.T_world_cam("cam1", np.array([t_ref]))[0]
    raw = renderer.render(torch.from_numpy(T0[:3, :3]), torch.from_numpy(T0[:3, 3]))
    return rect.rectify(raw, 1)
