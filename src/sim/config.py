"""Settings of a simulated recording, validated before anything is written.

``SimConfig.from_mapping(d)`` takes the keys of ``conf/simulate.yaml`` (nested ``imu``, ``mocap``,
``motion`` blocks) and raises a :class:`~src.utils.errors.UserError` naming the first invalid
field. The dataclass defaults are the one home of the simulator's defaults.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from src.formats.sensor import (
    READOUT_DIRECTIONS,
    TUM_RAW_RESOLUTION,
    TUM_READOUT_S,
    row_delay_from_readout,
)
from src.sim.rig import scaled_rig
from src.sim.scene import SCENES
from src.sim.trajectory import PRESETS, MotionSpec
from src.utils.errors import UserError

if TYPE_CHECKING:
    from src.formats.sensor import RigCalib

__all__ = ["FORMATS", "IMU_CALIBRATION_ERRORS", "ImuConfig", "MocapConfig", "SimConfig"]

FORMATS = ("tumrs", "whu", "euroc", "rosbag1", "rosbag2", "mcap", "gcsv")
_IMU_VECTORS = ("gyro_scale_error", "gyro_misalignment_rad")
# the IMU calibration errors (all 0 / unknown by default)
IMU_CALIBRATION_ERRORS = ("time_offset_s", "time_offset_known", *_IMU_VECTORS)


# the formats whose processing undistorts a fisheye only (no radtan lens)
_FISHEYE_FORMATS = ("tumrs", "whu")

# the motion keys of a replay (the others override MotionSpec fields)
_REPLAY_TIMING = {"gyro_log_start_s": 0.0, "gyro_log_speed": 1.0}  # defaults: from the start, as is
_REPLAY_KEYS = ("gyro_log", *_REPLAY_TIMING)


@dataclass(frozen=True)
class ImuConfig:
    """IMU model (BMI160 datasheet defaults, ``docs/simulator.md``).

    Noise densities are continuous-time (per sqrt(Hz)): per-sample std = density * sqrt(rate).
    Biases: a constant offset per sequence (std ``*_bias_init_std``) plus a random walk
    (``*_bias_rw``, per sqrt(s)). Set everything to 0 for a noise-free IMU.

    Calibration errors of a real rig (all 0 / false by default, i.e. a perfectly calibrated IMU):

    - ``time_offset_s``: the camera-IMU clock offset, Kalibr's ``timeshift_cam_imu``
      (``t_imu = t_cam + shift``): a sample taken at camera time ``t`` is stamped ``t + shift``
      in ``imu.txt``. ``time_offset_known``: whether the written ``camchain.yaml`` states it
      (true) or says 0 as an uncalibrated rig would (false).
    - ``gyro_scale_error``: per-axis fractional scale-factor error ``s`` (e.g. 0.005 = 0.5%).
    - ``gyro_misalignment_rad``: axis-angle of a small fixed rotation ``M`` between the IMU body
      axes (those of ``T_cam_imu``) and the gyroscope's sensing axes.

    The gyroscope reads ``diag(1 + s) M omega + b_g + n_g``; the accelerometer has no such errors.
    """

    rate_hz: float = 200.0
    gyro_noise_density: float = 1.2e-4  # rad/s/sqrt(Hz)
    acc_noise_density: float = 1.8e-3  # m/s^2/sqrt(Hz)
    gyro_bias_init_std: float = 5e-3  # rad/s
    acc_bias_init_std: float = 5e-2  # m/s^2
    gyro_bias_rw: float = 2e-5  # rad/s^2/sqrt(Hz)
    acc_bias_rw: float = 1e-3  # m/s^3/sqrt(Hz)
    margin_s: float = 0.5  # IMU samples this long before the first / after the last frame
    time_offset_s: float = 0.0  # s, timeshift_cam_imu (t_imu = t_cam + shift)
    time_offset_known: bool = False  # camchain.yaml states the offset (else 0.0)
    gyro_scale_error: tuple[float, float, float] = (0.0, 0.0, 0.0)  # fractional, per axis
    gyro_misalignment_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)  # axis-angle

    @property
    def stated_time_offset_s(self) -> float:
        """The camera-IMU offset the written calibration states: the true one when it is
        known, else 0."""
        return self.time_offset_s if self.time_offset_known else 0.0


@dataclass(frozen=True)
class MocapConfig:
    """Motion capture of ``T_world_imu``.

    Sequences ``N`` with ``N % trim_every == 0`` (0 = never) start ``trim_s`` after the first
    frame and end ``trim_s`` before the last readout ends (``trim_s`` drawn in ``trim_range_s``,
    at most a quarter of the recording),
    so a few frames at both ends lack coverage; the others cover ``margin_s`` beyond both ends.
    """

    rate_hz: float = 120.0
    pos_noise_std: float = 1e-3  # m
    rot_noise_std: float = 2e-3  # rad
    trim_every: int = 2
    trim_range_s: tuple[float, float] = (0.03, 0.12)
    margin_s: float = 0.5


@dataclass(frozen=True)
class SimConfig:
    """One simulated dataset; these defaults are ``python -m src.simulate``'s (conf/simulate.yaml
    composes them in).

    Attributes:
        out_dir: root folder: ``dataset-seq<N>/dso/...`` (``format=tumrs``) or
            ``<layout.seq_dir>/...`` (``format=whu``).
        seqs: sequence numbers (each has its own scene and path, deterministic in seed and N).
        frames: frames per sequence (at ``fps``).
        seed: random seed.
        preset: motion: handheld (rotation-dominant shaking) | rotation | translation | slow |
            fast (:data:`src.sim.trajectory.PRESETS`).
        raw_resolution: raw ``[W, H]`` of both cameras, any aspect; the principal point keeps
            the TUM rig's relative position (:func:`src.sim.rig.scaled_rig`).
        fov_deg: cam1's horizontal field of view (degrees, through its own lens model:
            :func:`src.sim.rig.horizontal_fov_deg`); both cameras' focal lengths follow it.
            ``null``: the TUM rig's (97.68 degrees), i.e. the TUM intrinsics scaled by
            ``W / 1280`` for the TUM lens.
        distortion_model: ``equidistant`` (the TUM rig's fisheye, the default) or ``radtan``
            (pinhole with k1, k2, p1, p2: ROS ``plumb_bob``; ``format=euroc``, the ROS bags and
            ``gcsv`` only: the TUM-RS and WHU-style processing undistort a fisheye).
        distortion: the model's 4 coefficients, on both cameras; ``null``: the TUM rig's own
            (equidistant only; radtan needs them).
        format: ``tumrs`` (``dataset-seqN/dso/``), ``whu`` (the layout of conf/data/whu.yaml),
            ``euroc`` (``dataset-seqN/mav0/``) or a ROS bag (``rosbag1``: ``dataset-seqN/seqN.bag``,
            ``rosbag2`` / ``mcap``: the bag folder ``dataset-seqN/seqN/``) with a Kalibr
            ``camchain-imucam.yaml`` beside it, or ``gcsv``: a video ``dataset-seqN/seqN.mp4``
            with its Gyroflow log ``seqN.gcsv`` and lens profile ``lens.json``.
        fps: frame rate (Hz).
        readout_direction: ``top_to_bottom`` (row 0 read first, the default) or
            ``bottom_to_top`` (row ``H - 1`` first; ``format=euroc`` only, whose camchain states
            it: the TUM-RS and WHU-style processing assume top-to-bottom).
        readout_s: rolling-shutter readout of one image, first row to last (s); row delay =
            readout_s / (H - 1) (:func:`src.formats.sensor.row_delay_from_readout`); the default
            is the TUM sensor's readout, kept at every raw size. ``null`` in a config = the default.
        exposure_ms: exposure written to times.txt (no motion blur is rendered).
        supersample_edges: 2x2 supersampling of pixels on geometric edges (textures are always
            mipmapped).
        progress: show progress bars.
        threads: torch threads in each rendering process (1 is fastest on a busy machine).
        workers: rendering processes (frames in parallel; each takes seconds to start, so this
            pays off on an otherwise idle machine); fewer than 8 frames per worker render here.
        n_boxes, n_panels: boxes and thin panels in the room.
        scene: ``room`` (default: boxes and panels in a room) or ``corridor`` (pillars and doors
            along a corridor's walls, the view along it, a near-level camera;
            :func:`src.sim.scene.generate_corridor`).
        min_depth_m: objects stay this far from the camera path (m).
        imu: :class:`ImuConfig` (BMI160 datasheet figures).
        mocap: :class:`MocapConfig` (motion capture of ``T_world_imu``).
        motion: overrides of the preset's statistics (:class:`src.sim.trajectory.MotionSpec`
            fields), e.g. ``{rot_rate_rms: 1.5, trans_speed_rms: 0.2}``; and ``gyro_log``: a
            recorded gyroscope replayed as the rotation (``docs/simulator.md``; the preset's
            rotation statistics are then unused, its translation kept: ``trans_speed_rms: 0``
            for none). ``python -m src.simulate`` reads the log (any recording the input layer
            opens, or a ``.gcsv``) and hands it to :func:`src.sim.record.record`.
        photos: a photograph or a folder of them (:func:`src.sim.textures.photo_files`) as the
            room's textures instead of the built-in bank (``scene=room`` only); ``null``: the
            built-in bank (``python -m src.simulate`` with ``motion.gyro_log`` defaults it to
            ``samples/phone-cc9pro-car/frames``).
    """

    out_dir: str = "data/sim_raw"
    seqs: tuple[int, ...] = (1, 2, 3)
    frames: int = 120
    seed: int = 0
    preset: str = "handheld"
    raw_resolution: tuple[int, int] = TUM_RAW_RESOLUTION
    fov_deg: float | None = None
    distortion_model: str = "equidistant"
    distortion: tuple[float, ...] | None = None
    format: str = "tumrs"
    fps: float = 20.0
    readout_s: float = TUM_READOUT_S
    readout_direction: str = "top_to_bottom"
    exposure_ms: float = 1.5
    supersample_edges: bool = True
    progress: bool = True
    threads: int = 1
    workers: int = 1
    n_boxes: int = 7
    n_panels: int = 4
    scene: str = "room"
    min_depth_m: float = 0.5
    imu: ImuConfig = field(default_factory=ImuConfig)
    mocap: MocapConfig = field(default_factory=MocapConfig)
    motion: dict[str, float] = field(default_factory=dict)
    photos: str | None = None

    @property
    def gyro_log(self) -> str | None:
        """The replayed gyroscope log (``motion.gyro_log``), or None."""
        return self.motion.get("gyro_log")

    @property
    def gyro_log_timing(self) -> tuple[float, float]:
        """``(start_s, speed)`` of the replay (``motion.gyro_log_start_s``, default 0: from the
        log's first sample; ``motion.gyro_log_speed``, default 1: as recorded;
        :meth:`src.sim.trajectory.GyroLog.retimed`)."""
        start, speed = (float(self.motion.get(k, d)) for k, d in _REPLAY_TIMING.items())
        return start, speed

    @property
    def rig(self) -> RigCalib:
        """Both cameras of these settings (:func:`src.sim.rig.scaled_rig`)."""
        return scaled_rig(self.raw_resolution, self.fov_deg, self.distortion_model, self.distortion)

    @property
    def row_delay_s(self) -> float:
        """Seconds per raw row (:func:`src.formats.sensor.row_delay_from_readout`)."""
        return row_delay_from_readout(self.readout_s, self.raw_resolution[1])

    @property
    def motion_spec(self) -> MotionSpec:
        """The preset's ``MotionSpec`` with the ``motion`` overrides applied."""
        stats = {k: v for k, v in self.motion.items() if k not in _REPLAY_KEYS}
        return dataclasses.replace(PRESETS[self.preset], **stats)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["seqs"] = list(self.seqs)
        d["raw_resolution"] = list(self.raw_resolution)
        if self.distortion is not None:
            d["distortion"] = list(self.distortion)
        d["mocap"]["trim_range_s"] = list(self.mocap.trim_range_s)
        for name in _IMU_VECTORS:
            d["imu"][name] = list(getattr(self.imu, name))
        return d

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any]) -> SimConfig:
        """Build and validate; unknown keys and invalid values raise ValueError naming them."""
        cfg = {k: v for k, v in dict(cfg).items() if not (k == "readout_s" and v is None)}
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(cfg) - names)
        if unknown:
            raise UserError(f"unknown simulator setting(s) {unknown}; known: {sorted(names)}")
        sub = {}
        for key, sub_cls in (("imu", ImuConfig), ("mocap", MocapConfig)):
            block = dict(cfg.pop(key, None) or {})
            sub_names = {f.name for f in dataclasses.fields(sub_cls)}
            bad = sorted(set(block) - sub_names)
            if bad:
                raise UserError(f"unknown setting(s) {[f'{key}.{b}' for b in bad]}")
            if "trim_range_s" in block:
                block["trim_range_s"] = tuple(float(x) for x in block["trim_range_s"])
            for vec in _IMU_VECTORS:
                if vec in block:
                    v = block[vec]
                    block[vec] = (v,) * 3 if isinstance(v, int | float) else tuple(v)
            sub[key] = sub_cls(**block)
        if "seqs" in cfg:
            seqs = cfg["seqs"]
            cfg["seqs"] = (seqs,) if isinstance(seqs, int) else tuple(seqs)
        if "raw_resolution" in cfg:
            cfg["raw_resolution"] = tuple(cfg["raw_resolution"])
        if cfg.get("distortion") is not None and not isinstance(cfg["distortion"], str | Mapping):
            cfg["distortion"] = tuple(cfg["distortion"])
        if "motion" in cfg:  # conf/simulate.yaml's motion.gyro_log: null is no replay
            motion = dict(cfg["motion"] or {})
            cfg["motion"] = {k: v for k, v in motion.items() if not (k == "gyro_log" and v is None)}
        out = cls(**cfg, **sub)
        out.validate()
        return out

    def validate(self) -> None:
        """Raise ValueError naming the first invalid field."""

        def need(cond: bool, name: str, what: str, value: Any) -> None:
            if not cond:
                raise UserError(f"simulator setting {name} {what}, got {value!r}")

        def positive(name: str, value: Any) -> None:
            ok = isinstance(value, (int, float)) and math.isfinite(value) and value > 0
            need(ok, name, "must be a finite number > 0", value)

        def non_negative(name: str, value: Any) -> None:
            ok = isinstance(value, (int, float)) and math.isfinite(value) and value >= 0
            need(ok, name, "must be a finite number >= 0", value)

        need(self.preset in PRESETS, "preset", f"must be one of {sorted(PRESETS)}", self.preset)
        need(self.format in FORMATS, "format", f"must be one of {list(FORMATS)}", self.format)
        need(self.scene in SCENES, "scene", f"must be one of {list(SCENES)}", self.scene)
        need(
            len(self.seqs) > 0 and all(isinstance(s, int) and s > 0 for s in self.seqs)
            and len(set(self.seqs)) == len(self.seqs),
            "seqs", "must be distinct positive integers", list(self.seqs),
        )  # fmt: skip
        need(isinstance(self.frames, int) and self.frames > 0, "frames", "must be an int > 0",
             self.frames)  # fmt: skip
        need(isinstance(self.seed, int) and self.seed >= 0, "seed", "must be an int >= 0",
             self.seed)  # fmt: skip
        res = self.raw_resolution
        need(len(res) == 2 and all(isinstance(x, int) for x in res), "raw_resolution",
             "must be [W, H] integers", list(res))  # fmt: skip
        need(self.distortion_model == "equidistant" or self.format not in _FISHEYE_FORMATS,
             "distortion_model", f"{self.distortion_model} is not recorded with format="
             f"{self.format} (the TUM-RS stereo rectification and the WHU-style layout's "
             "undistortion are fisheye only; formats euroc, rosbag1, rosbag2, mcap and gcsv "
             "state a radtan lens)", self.distortion_model)  # fmt: skip
        _ = self.rig  # size, field of view and lens checks, each message names its key
        need(isinstance(self.threads, int) and self.threads >= 1, "threads", "must be an int >= 1",
             self.threads)  # fmt: skip
        need(isinstance(self.workers, int) and self.workers >= 1, "workers", "must be an int >= 1",
             self.workers)  # fmt: skip
        positive("fps", self.fps)
        positive("readout_s", self.readout_s)
        need(self.readout_s < 1.0 / self.fps, "readout_s",
             f"(one rolling-shutter readout) must be shorter than the frame interval "
             f"1/fps = {1.0 / self.fps:.6f} s", self.readout_s)  # fmt: skip
        need(self.readout_direction in READOUT_DIRECTIONS, "readout_direction",
             f"must be one of {list(READOUT_DIRECTIONS)}", self.readout_direction)  # fmt: skip
        need(self.readout_direction == "top_to_bottom" or self.format == "euroc",
             "readout_direction", "bottom_to_top is recorded with format=euroc only (its "
             "camchain states the direction; the TUM-RS and WHU-style processing assume "
             "top-to-bottom)", self.readout_direction)  # fmt: skip
        positive("exposure_ms", self.exposure_ms)
        non_negative("min_depth_m", self.min_depth_m)
        need(isinstance(self.n_boxes, int) and self.n_boxes >= 0, "n_boxes", "must be an int >= 0",
             self.n_boxes)  # fmt: skip
        need(isinstance(self.n_panels, int) and self.n_panels >= 1, "n_panels",
             "must be an int >= 1", self.n_panels)  # fmt: skip
        positive("imu.rate_hz", self.imu.rate_hz)
        imu_special = {"rate_hz", *IMU_CALIBRATION_ERRORS}
        for f in dataclasses.fields(ImuConfig):
            if f.name not in imu_special:
                non_negative(f"imu.{f.name}", getattr(self.imu, f.name))
        off = self.imu.time_offset_s
        ok = isinstance(off, int | float) and not isinstance(off, bool) and math.isfinite(off)
        need(ok and abs(off) < 1.0, "imu.time_offset_s", "must be seconds with |offset| < 1", off)
        known = self.imu.time_offset_known
        need(isinstance(known, bool), "imu.time_offset_known", "must be true or false", known)
        for name in _IMU_VECTORS:
            v = getattr(self.imu, name)
            ok = len(v) == 3 and all(
                isinstance(x, int | float) and math.isfinite(x) and abs(x) < 0.5 for x in v
            )
            need(ok, f"imu.{name}", "must be 3 finite numbers (or one) below 0.5 in size", list(v))
        positive("mocap.rate_hz", self.mocap.rate_hz)
        for name in ("pos_noise_std", "rot_noise_std", "margin_s"):
            non_negative(f"mocap.{name}", getattr(self.mocap, name))
        need(isinstance(self.mocap.trim_every, int) and self.mocap.trim_every >= 0,
             "mocap.trim_every", "must be an int >= 0", self.mocap.trim_every)  # fmt: skip
        lo, hi = self.mocap.trim_range_s
        need(0 <= lo <= hi, "mocap.trim_range_s", "must be [lo, hi] with 0 <= lo <= hi",
             list(self.mocap.trim_range_s))  # fmt: skip
        spec_fields = {f.name for f in dataclasses.fields(MotionSpec)} | set(_REPLAY_KEYS)
        bad = sorted(set(self.motion) - spec_fields)
        need(not bad, "motion", f"keys must be among {sorted(spec_fields)}", bad)
        log = self.gyro_log
        need(log is None or (isinstance(log, str) and log != ""), "motion.gyro_log",
             "must be a file path", log)  # fmt: skip
        start, speed = (self.motion.get(k, d) for k, d in _REPLAY_TIMING.items())
        need(isinstance(start, (int, float)) and start >= 0, "motion.gyro_log_start_s",
             "must be a number of seconds >= 0", start)  # fmt: skip
        need(isinstance(speed, (int, float)) and speed > 0, "motion.gyro_log_speed",
             "must be a number > 0", speed)  # fmt: skip
        need(log is not None or (start, speed) == tuple(_REPLAY_TIMING.values()),
             "motion.gyro_log_start_s / gyro_log_speed", "need motion.gyro_log",
             {k: v for k, v in self.motion.items() if k.startswith("gyro_log_")})  # fmt: skip
        need(self.photos is None or (isinstance(self.photos, str) and self.photos != ""),
             "photos", "must be a photograph or a folder of them", self.photos)  # fmt: skip
        need(self.photos is None or self.scene == "room", "photos",
             "textures scene=room only (the corridor has its own straight-edged textures)",
             self.photos)  # fmt: skip
        spec = self.motion_spec
        non_negative("motion.rot_rate_rms", spec.rot_rate_rms)
        non_negative("motion.trans_speed_rms", spec.trans_speed_rms)
        for name in ("rot_freq_hz", "trans_freq_hz"):
            band = tuple(getattr(spec, name))
            need(len(band) == 2 and 0 < band[0] <= band[1], f"motion.{name}",
                 "must be [lo, hi] with 0 < lo <= hi", list(band))  # fmt: skip
