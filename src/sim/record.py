"""Record simulated sequences: plan (pure, validated) then write (resumable, atomic).

``record(cfg)`` first plans every sequence (scene, trajectory, sensors; checks any existing
recording was made with the same settings) and only then writes. Per sequence it writes the truth
folder ``sim/`` first, then the images of the frames not yet on disk (both cameras; progress bar),
then the text files of the layout once, atomically. Running it again on a finished or interrupted
recording completes it without redoing finished frames.

Time base: sequence ``N`` has time origin ``t0 = N * 1000 s`` and its first frame 1 s later; frame
``k`` is at ``first + round(k * 1e9 / fps)`` ns. Small clock values keep float seconds exact to
~1e-13 s (a 1.5e9 s epoch would leave only ~0.24 us), while the int64 ns names still exceed 2^31.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import shutil
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from src.formats.euroc import images_csv_text, imu_csv_text, sensor_yaml_text
from src.formats.gcsv import camera_imu_gcsv_text
from src.formats.kalibr import camchain_block, kalibr_camchain_text, rig_camchain_text
from src.formats.recording import BAG_FORMATS, RsCamera, camera_from_calib
from src.formats.sensor import CameraCalib, RigCalib
from src.formats.textio import format_time
from src.formats.whu import WhuLayout, load_layout
from src.geometry import axis_angle_to_matrix
from src.sim.config import IMU_CALIBRATION_ERRORS, SimConfig
from src.sim.renderer import Renderer
from src.sim.scene import Scene, generate_corridor, generate_scene, sample_corridor, sample_room
from src.sim.sensors import ImuData, MocapData, sample_times, simulate_imu, simulate_mocap
from src.sim.textures import photo_bank, photo_files, photo_texture, texture_bank
from src.sim.trajectory import GyroLog, replay_trajectory, sample_trajectory
from src.sim.truth import SimTruth, rig_to_dict
from src.sim.writers import (
    BAG_TOPICS,
    gt_csv_text,
    imu_text,
    lens_profile,
    times_text,
    whu_texts,
    write_sim_bag,
    write_sim_video,
)
from src.utils.errors import UserError
from src.utils.io import atomic_write, remove_stray_temps, save_json_atomic, save_png_atomic

__all__ = [
    "EUROC_CAMERAS",
    "SequencePlan",
    "bag_path",
    "euroc_camera",
    "plan_sequence",
    "record",
    "record_dataset",
    "replay_frames",
    "scene_textures",
    "sequence_dir",
]

_NS = 1_000_000_000
# cam0 looking along world +x, level: columns are the camera axes (x right, y down, z forward)
_R_LOOK = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
_STREAM_SCENE, _STREAM_TRAJ, _STREAM_IMU, _STREAM_MOCAP = 0, 1, 2, 3
# settings that do not change the content of a sequence
_NOT_CONTENT = ("out_dir", "seqs", "progress", "threads", "workers")
# format=euroc: the EuRoC camera folder -> the simulated camera it records
EUROC_CAMERAS = {"cam0": "cam1"}


def _corridor_textures() -> dict[str, int | tuple[int, ...]]:
    """The bank's straight-edged textures for the corridor (names: src.sim.textures)."""
    names = texture_bank().names
    idx = {n: names.index(n) for n in ("brick", "procedural_2", "procedural_3", "procedural_4")}
    return {
        "walls": (idx["procedural_3"], idx["brick"]),  # tiles / bricks
        "floor": idx["procedural_2"],  # checkers
        "ceiling": idx["procedural_3"],
        "pillars": idx["procedural_4"],  # vertical stripes
        "doors": (idx["procedural_4"], idx["procedural_2"]),
    }


def _rng(cfg: SimConfig, seq: int, stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([cfg.seed, seq, stream]))


def sequence_dir(cfg: SimConfig, seq: int, layout: WhuLayout | None = None) -> Path:
    """``out_dir/dataset-seqN`` (tumrs, euroc, the bags) or ``out_dir/<layout.seq_dir>`` (whu)."""
    if cfg.format != "whu":
        return Path(cfg.out_dir) / f"dataset-seq{seq}"
    return Path(cfg.out_dir) / (layout or WhuLayout()).seq_dir.format(n=seq)


@dataclass
class SequencePlan:
    """Everything of one sequence, computed before anything is written."""

    seq: int
    root: Path
    truth: SimTruth
    imu: ImuData
    mocap: MocapData
    meta: dict[str, Any]
    textures: list[np.ndarray] | None = None


def _content_settings(cfg: SimConfig) -> dict[str, Any]:
    d = cfg.to_dict()
    for key in _NOT_CONTENT:
        d.pop(key)
    # the IMU calibration errors are recorded only when set, so recordings made before they
    # existed (all at their defaults) stay the same recording
    default = SimConfig().to_dict()["imu"]
    for key in IMU_CALIBRATION_ERRORS:
        if d["imu"][key] == default[key]:
            d["imu"].pop(key)
    # likewise the readout direction (top-to-bottom before it existed)
    if d["readout_direction"] == "top_to_bottom":
        d.pop("readout_direction")
    if d["scene"] == "room":  # likewise the scene kind, added later
        d.pop("scene")
    if d["photos"] is None:  # likewise the photo textures
        d.pop("photos")
    # likewise the camera's field of view and lens (the TUM rig's before they existed)
    for key, default in (("fov_deg", None), ("distortion_model", "equidistant"),
                         ("distortion", None)):  # fmt: skip
        if d[key] == default:
            d.pop(key)
    return d


def replay_frames(cfg: SimConfig, log: GyroLog) -> int:
    """Frames of a replay: as many as the log covers from its first sample (a frame's readout
    inside it), ``cfg.frames`` at most.

    Raises:
        UserError: the log has fewer than 2 samples per frame, or covers fewer than 2 frames
            (the message names the file).
    """
    ns = np.asarray(log.ns, dtype=np.int64)
    step = float(np.median(np.diff(ns))) * 1e-9 if len(ns) > 1 else math.inf
    if not step * cfg.fps <= 0.5:
        rate = 1.0 / step if math.isfinite(step) else 0.0
        raise UserError(
            f"motion.gyro_log={log.source}: {len(ns)} samples at {rate:.1f} Hz, fewer than 2 per "
            f"frame at fps={cfg.fps:g} (a replay needs a gyro rate >= {2 * cfg.fps:g} Hz)"
        )
    span = (int(ns[-1]) - int(ns[0])) * 1e-9
    covered = math.floor((span - cfg.readout_s) * cfg.fps) + 1
    if covered < 2:
        raise UserError(
            f"motion.gyro_log={log.source}: {span:.3f} s of samples cover {max(covered, 0)} "
            f"frame(s) at fps={cfg.fps:g}; a replay needs at least 2"
        )
    return min(cfg.frames, covered)


def scene_textures(cfg: SimConfig) -> tuple[list[np.ndarray], list[str]] | None:
    """The photo textures of ``cfg.photos`` and their file names, or None (the built-in bank)."""
    if cfg.photos is None:
        return None
    files = photo_files(cfg.photos)
    return [photo_texture(f) for f in files], [f.name for f in files]


def plan_sequence(
    cfg: SimConfig,
    seq: int,
    layout: WhuLayout | None = None,
    replay: GyroLog | None = None,
    textures: tuple[list[np.ndarray], list[str]] | None = None,
) -> SequencePlan:
    """Scene, trajectory, IMU and mocap of sequence ``seq`` (deterministic in seed and seq).

    Args:
        replay: the log of ``cfg.gyro_log`` (its rotation replaces the preset's; the log's first
            sample is the first frame's time).
        textures: :func:`scene_textures` of ``cfg``.

    Raises:
        ValueError: the sequence folder holds a recording made with other settings.
    """
    if (cfg.gyro_log is None) != (replay is None):
        raise UserError(
            "motion.gyro_log and the replayed log go together (python -m src.simulate reads the "
            "log named by motion.gyro_log)"
        )
    rig: RigCalib = cfg.rig
    spec = cfg.motion_spec
    rng_scene = _rng(cfg, seq, _STREAM_SCENE)
    if cfg.scene == "corridor":
        room_half, p0, yaw = sample_corridor(rng_scene)
        pitch = rng_scene.uniform(-0.05, 0.05)  # a near-level camera: vertical edges stay upright
    else:
        room_half, p0, yaw = sample_room(rng_scene)
        pitch = -rng_scene.uniform(0.0, 0.25)
    R_world_cam0 = (
        axis_angle_to_matrix(torch.tensor([0.0, 0.0, yaw], dtype=torch.float64)).numpy()
        @ _R_LOOK
        @ axis_angle_to_matrix(torch.tensor([pitch, 0.0, 0.0], dtype=torch.float64)).numpy()
    )
    R_base = R_world_cam0 @ rig.cam0.T_cam_imu[:3, :3]
    t0_ns = 1000 * seq * _NS
    traj = sample_trajectory(_rng(cfg, seq, _STREAM_TRAJ), spec, p0, R_base, t0_ns)
    frames = cfg.frames
    if replay is not None:
        R_imu_cam1 = rig.cam1.T_cam_imu[:3, :3].T
        traj = replay_trajectory(traj, replay, R_imu_cam1, start_tau=1.0)  # first frame: t0 + 1 s
        frames = replay_frames(cfg, replay)
    bank = texture_bank() if textures is None else photo_bank(*textures)
    lever = max(float(np.linalg.norm(getattr(rig, c).T_cam_imu[:3, 3])) for c in ("cam0", "cam1"))
    keepout = cfg.min_depth_m + traj.max_excursion() + lever
    if cfg.scene == "corridor":
        scene: Scene = generate_corridor(rng_scene, room_half, p0, keepout, _corridor_textures())
    else:
        scene = generate_scene(
            rng_scene, room_half, p0, yaw, keepout, len(bank), cfg.n_boxes, cfg.n_panels
        )
    first = t0_ns + _NS
    frame_ns = first + np.round(np.arange(frames) * (_NS / cfg.fps)).astype(np.int64)
    readout_ns = round(cfg.readout_s * _NS)
    last_end = int(frame_ns[-1]) + readout_ns

    imu_ns = sample_times(
        first - int(cfg.imu.margin_s * _NS), last_end + int(cfg.imu.margin_s * _NS), cfg.imu.rate_hz
    )
    imu = simulate_imu(traj, imu_ns, cfg.imu, _rng(cfg, seq, _STREAM_IMU))
    rng_mocap = _rng(cfg, seq, _STREAM_MOCAP)
    m = cfg.mocap
    if m.trim_every and seq % m.trim_every == 0:
        # trimmed, but never by more than a quarter of the recording at each end
        span = last_end - first
        start = first + min(int(rng_mocap.uniform(*m.trim_range_s) * _NS), span // 4)
        end = last_end - min(int(rng_mocap.uniform(*m.trim_range_s) * _NS), span // 4)
    else:
        start, end = first - int(m.margin_s * _NS), last_end + int(m.margin_s * _NS)
    mocap = simulate_mocap(traj, sample_times(start, end, m.rate_hz), m, rng_mocap)

    meta = {
        "version": 1,
        "seq": seq,
        "format": cfg.format,
        "settings": _content_settings(cfg),
        "row_delay_s": cfg.row_delay_s,
        "readout_s": cfg.readout_s,
        "frame_ns": frame_ns.tolist(),
        "mocap_range_ns": [int(mocap.ns[0]), int(mocap.ns[-1])],
        "gs_instant": "first_row",
    }
    if cfg.readout_direction != "top_to_bottom":
        meta["readout_direction"] = cfg.readout_direction
    if textures is not None:
        meta["textures"] = list(textures[1])
    if layout is not None:
        meta["whu_layout"] = layout.to_dict()
    if cfg.format == "euroc":
        meta["euroc_cameras"] = dict(EUROC_CAMERAS)
    if cfg.format in BAG_FORMATS:
        meta["bag_topics"] = dict(BAG_TOPICS)
    root = sequence_dir(cfg, seq, layout)
    meta_path = root / "sim" / "meta.json"
    if meta_path.is_file():
        old = json.loads(meta_path.read_text(encoding="utf-8"))
        if old != json.loads(json.dumps(meta)):
            diff = sorted(
                k
                for k in set(old.get("settings", {})) | set(meta["settings"])
                if old.get("settings", {}).get(k) != meta["settings"].get(k)
            ) or sorted(k for k in set(old) | set(meta) if old.get(k) != meta.get(k))
            raise UserError(
                f"{root} holds a recording made with other settings (differs in {diff}); "
                "use another out_dir or delete that folder"
            )
    truth = SimTruth(
        scene, traj, rig, cfg.row_delay_s, frame_ns, imu.ns, imu.bias_gyro, imu.bias_acc, meta,
        None if textures is None else bank,
    )  # fmt: skip
    return SequencePlan(seq=seq, root=root, truth=truth, imu=imu, mocap=mocap, meta=meta,
                        textures=None if textures is None else textures[0])  # fmt: skip


def _write_truth(plan: SequencePlan) -> None:
    sim = plan.root / "sim"
    sim.mkdir(parents=True, exist_ok=True)
    t = plan.truth
    files = {
        "rig.json": rig_to_dict(t.rig),
        "scene.json": t.scene.to_dict(),
        "trajectory.json": t.trajectory.to_dict(),
    }
    for name, obj in files.items():
        if not (sim / name).is_file():
            save_json_atomic(sim / name, obj, indent=1, sort_keys=True)
    if not (sim / "biases.csv").is_file():
        lines = ["# timestamp[ns],bgx,bgy,bgz[rad/s],bax,bay,baz[m/s^2]"]
        lines += [
            ",".join([str(int(n)), *(repr(float(x)) for x in (*g, *a))])
            for n, g, a in zip(plan.imu.ns, plan.imu.bias_gyro, plan.imu.bias_acc, strict=True)
        ]
        atomic_write(sim / "biases.csv", "\n".join(lines) + "\n")
    for i, image in enumerate(plan.textures or []):
        (sim / "textures").mkdir(exist_ok=True)
        if not (sim / "textures" / f"{i}.png").is_file():
            save_png_atomic(sim / "textures" / f"{i}.png", image)
    # meta.json last: its presence marks a complete truth folder
    if not (sim / "meta.json").is_file():
        save_json_atomic(sim / "meta.json", plan.meta, indent=1, sort_keys=True)


class _FrameRenderer:
    """Renders and writes the images of frames of one sequence (in this or a worker process)."""

    def __init__(self, truth: SimTruth, supersample_edges: bool):
        self.truth = truth
        bank = truth.texture_bank()
        self.renderers = {
            cam: Renderer(truth.scene, bank, getattr(truth.rig, cam), supersample_edges)
            for cam in ("cam0", "cam1")
        }

    def __call__(self, ns: int, jobs: list[tuple[str, str, str]]) -> int:
        """``jobs``: ``(png path, camera, "gs" | "rs")`` of frame ``ns``."""
        truth = self.truth
        for path, cam, shutter in jobs:
            tau = truth.row_tau(ns) if shutter == "rs" else truth.tau(np.int64(ns))
            T = truth.pose_tau(cam, tau)
            save_png_atomic(Path(path), self.renderers[cam].render(T[:, :3, :3], T[:, :3, 3]))
        return ns


_WORKER_STATE: dict[str, Any] = {}


def _init_worker(threads: int, supersample_edges: bool) -> None:
    torch.set_num_threads(threads)
    _WORKER_STATE.update(supersample_edges=supersample_edges, renderers={})


def _work(seq_root: str, ns: int, jobs: list[tuple[str, str, str]]) -> int:
    """Worker task: the truth is read back from ``seq_root/sim`` (exact JSON round trip)."""
    cache = _WORKER_STATE["renderers"]
    if seq_root not in cache:
        cache.clear()
        cache[seq_root] = _FrameRenderer(
            SimTruth.load(seq_root), _WORKER_STATE["supersample_edges"]
        )
    return cache[seq_root](ns, jobs)


class _Pool:
    """A lazily started pool of ``workers`` spawned processes (one torch thread each)."""

    def __init__(self, cfg: SimConfig):
        self.cfg = cfg
        self.executor: ProcessPoolExecutor | None = None

    def get(self) -> ProcessPoolExecutor:
        if self.executor is None:
            self.executor = ProcessPoolExecutor(
                max_workers=self.cfg.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_worker,
                initargs=(self.cfg.threads, self.cfg.supersample_edges),
            )
        return self.executor

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)
            self.executor = None


def _render_frames(
    plan: SequencePlan,
    cfg: SimConfig,
    targets: list[tuple[Path, str, str]],
    pool: _Pool,
    name: Callable[[int], str] = "{}.png".format,
) -> None:
    """Render the missing images of the sequence.

    Args:
        targets: ``(folder, camera, "gs" | "rs")`` per image stream.
        pool: worker processes, used when there are at least ``8 * workers`` frames to do (a
            worker takes seconds to start).
        name: image file name of the frame at ``ns``.
    """
    truth = plan.truth
    for folder, _, _ in targets:
        folder.mkdir(parents=True, exist_ok=True)
    todo = []
    for ns in truth.frame_ns.tolist():
        jobs = [(str(f / name(ns)), c, s) for f, c, s in targets if not (f / name(ns)).is_file()]
        if jobs:
            todo.append((ns, jobs))
    n = len(truth.frame_ns)
    bar = tqdm(total=n, initial=n - len(todo), desc=plan.root.name, unit="frame",
               disable=not cfg.progress)  # fmt: skip
    with bar:
        if cfg.workers > 1 and len(todo) >= 8 * cfg.workers:
            ex = pool.get()
            futures = [ex.submit(_work, str(plan.root), ns, jobs) for ns, jobs in todo]
            for fut in as_completed(futures):
                fut.result()
                bar.update(1)
        elif todo:
            render = _FrameRenderer(truth, cfg.supersample_edges)
            for ns, jobs in todo:
                render(ns, jobs)
                bar.update(1)


def _write_tumrs(plan: SequencePlan, cfg: SimConfig, pool: _Pool) -> None:
    dso = plan.root / "dso"
    _render_frames(
        plan,
        cfg,
        [(dso / "cam0" / "images", "cam0", "gs"), (dso / "cam1" / "images", "cam1", "rs")],
        pool,
    )
    texts = {
        dso / "camchain.yaml": lambda: rig_camchain_text(
            plan.truth.rig, plan.truth.row_delay_s, cfg.imu.stated_time_offset_s
        ),
        dso / "imu.txt": lambda: imu_text(plan.imu.ns, plan.imu.gyro, plan.imu.acc),
        dso / "gt_imu.csv": lambda: gt_csv_text(plan.mocap.ns, plan.mocap.t, plan.mocap.q_wxyz),
        dso / "cam0" / "times.txt": lambda: times_text(plan.truth.frame_ns, cfg.exposure_ms),
    }
    for path, make in texts.items():
        if not path.is_file():
            atomic_write(path, make())


def _write_whu(plan: SequencePlan, cfg: SimConfig, layout: WhuLayout, pool: _Pool) -> None:
    root = plan.root
    _render_frames(
        plan,
        cfg,
        [(root / layout.rs_images, "cam1", "rs"), (root / layout.gs_images, "cam1", "gs")],
        pool,
        name=lambda ns: layout.image_name.format(stamp=format_time(ns, layout.time_unit)),
    )
    texts = whu_texts(
        layout,
        plan.truth.rig,
        plan.truth.row_delay_s,
        plan.truth.frame_ns,
        (plan.imu.ns, plan.imu.gyro, plan.imu.acc),
        (plan.mocap.ns, plan.mocap.t, plan.mocap.q_wxyz),
    )
    for rel, content in texts.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.is_file():
            atomic_write(path, content)


def _write_euroc(plan: SequencePlan, cfg: SimConfig, pool: _Pool) -> None:
    """EuRoC / ASL layout: the RS camera (the rig's cam1) as ``mav0/cam0``, the IMU as
    ``mav0/imu0``, a Kalibr ``camchain-imucam.yaml`` with its ``line_delay``."""
    mav0 = plan.root / "mav0"
    _render_frames(plan, cfg, [(mav0 / "cam0" / "data", "cam1", "rs")], pool)
    camera = euroc_camera(
        plan.truth.rig.cam1,
        plan.truth.row_delay_s,
        cfg.imu.stated_time_offset_s,
        plan.truth.readout_direction,
    )
    texts = {
        mav0 / "cam0" / "data.csv": lambda: images_csv_text(plan.truth.frame_ns),
        mav0 / "cam0" / "sensor.yaml": lambda: sensor_yaml_text(
            camera, cfg.fps, "simulated rolling-shutter camera (src.simulate format=euroc)"
        ),
        mav0 / "imu0" / "data.csv": lambda: imu_csv_text(plan.imu.ns, plan.imu.gyro, plan.imu.acc),
        plan.root / "camchain-imucam.yaml": lambda: kalibr_camchain_text(
            {"cam0": camchain_block(camera, "/cam0/image_raw")}
        ),
    }
    for path, make in texts.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.is_file():
            atomic_write(path, make())


def bag_path(root: Path, seq: int, kind: str) -> Path:
    """The bag of sequence ``seq`` in its folder ``root``: ``seqN.bag`` (ROS 1) or the ROS 2 bag
    folder ``seqN``."""
    return root / (f"seq{seq}.bag" if kind == "rosbag1" else f"seq{seq}")


def _write_bag(plan: SequencePlan, cfg: SimConfig, pool: _Pool) -> None:
    """A ROS bag (``src.sim.writers.write_sim_bag``) of the RS camera (the rig's cam1) and the
    IMU, and a Kalibr ``camchain-imucam.yaml`` beside it (``line_delay``, ``T_cam_imu``, topic
    ``/cam0/image_raw``). The frames are rendered into ``.render/`` first (resumable), packed
    into the bag (written under a temporary name) and deleted."""
    root = plan.root
    bag = bag_path(root, plan.seq, cfg.format)
    camera = euroc_camera(plan.truth.rig.cam1, plan.truth.row_delay_s, cfg.imu.stated_time_offset_s)
    chain = root / "camchain-imucam.yaml"
    if not chain.is_file():
        atomic_write(
            chain, kalibr_camchain_text({"cam0": camchain_block(camera, BAG_TOPICS["image"])})
        )
    if bag.exists():
        return
    staging = root / ".render"
    _render_frames(plan, cfg, [(staging, "cam1", "rs")], pool)
    images = [staging / f"{int(t)}.png" for t in plan.truth.frame_ns]
    write_sim_bag(bag, cfg.format, plan.truth.frame_ns, images,
                  (plan.imu.ns, plan.imu.gyro, plan.imu.acc), camera)  # fmt: skip
    shutil.rmtree(staging, ignore_errors=True)


def _write_gcsv(plan: SequencePlan, cfg: SimConfig, pool: _Pool) -> None:
    """A video with a Gyroflow log: ``seqN.mp4`` (lossless H.264 of the RS camera, the rig's
    cam1, presented at the frame stamps: ``src.sim.writers.write_sim_video``), ``seqN.gcsv`` (the
    IMU rotated into Gyroflow's axes, ``orientation`` XYZ, the readout as
    ``frame_readout_time``; the camera's lever arm is dropped, as a log of a camera's own
    gyro has none) and ``lens.json`` (a Gyroflow lens profile of cam1's lens:
    ``src.sim.writers.lens_profile``)."""
    root = plan.root
    truth = plan.truth
    cam = truth.rig.cam1
    video, log_path, lens = (
        root / f"seq{plan.seq}.mp4",
        root / f"seq{plan.seq}.gcsv",
        root / "lens.json",
    )
    if not lens.is_file():
        doc = lens_profile(f"src.simulate seq{plan.seq}", cam, cfg.readout_s, cfg.fps)
        save_json_atomic(lens, doc, indent=1)
    if not log_path.is_file():
        text = camera_imu_gcsv_text(plan.imu.ns, plan.imu.gyro, plan.imu.acc,
                                    cam.T_cam_imu[:3, :3], cfg.readout_s)  # fmt: skip
        atomic_write(log_path, text)
    if video.is_file():
        return
    staging = root / ".render"
    _render_frames(plan, cfg, [(staging, "cam1", "rs")], pool)
    images = [staging / f"{int(t)}.png" for t in truth.frame_ns]
    write_sim_video(video, truth.frame_ns, images, cfg.fps)
    shutil.rmtree(staging, ignore_errors=True)


def euroc_camera(
    cam: CameraCalib,
    row_delay_s: float,
    timeshift_cam_imu: float = 0.0,
    readout_direction: str = "top_to_bottom",
) -> RsCamera:
    """The simulated RS camera as written to the EuRoC camchain (its lens model), stating
    ``timeshift_cam_imu`` (``imu.time_offset_s`` when ``imu.time_offset_known``, else 0) and
    the readout direction."""
    camera = camera_from_calib(cam, row_delay_s, Path("camchain-imucam.yaml"), "line_delay")
    return replace(
        camera, timeshift_cam_imu_s=float(timeshift_cam_imu), readout_direction=readout_direction
    )


def record(
    cfg: SimConfig, layout: WhuLayout | None = None, replay: GyroLog | None = None
) -> list[Path]:
    """Record every sequence of ``cfg`` (see the module docstring); returns their folders.

    ``replay``: the gyroscope log of ``cfg.gyro_log`` (every sequence replays it, each in its
    own room; from ``motion.gyro_log_start_s`` at ``motion.gyro_log_speed``,
    :attr:`SimConfig.gyro_log_timing`)."""
    if replay is not None:
        replay = replay.retimed(*cfg.gyro_log_timing)
    if cfg.format == "whu":
        layout = load_layout(layout)
    threads = torch.get_num_threads()
    # many small tensor ops: one thread per process is much faster than two on a busy machine
    torch.set_num_threads(cfg.threads)
    pool = _Pool(cfg)
    try:
        textures = scene_textures(cfg)
        plans = [
            plan_sequence(cfg, seq, layout if cfg.format == "whu" else None, replay, textures)
            for seq in cfg.seqs
        ]
        for plan in plans:
            remove_stray_temps(plan.root)
            _write_truth(plan)
            if cfg.format == "tumrs":
                _write_tumrs(plan, cfg, pool)
            elif cfg.format == "euroc":
                _write_euroc(plan, cfg, pool)
            elif cfg.format in BAG_FORMATS:
                _write_bag(plan, cfg, pool)
            elif cfg.format == "gcsv":
                _write_gcsv(plan, cfg, pool)
            else:
                _write_whu(plan, cfg, layout, pool)
    finally:
        pool.close()
        torch.set_num_threads(threads)
    return [p.root for p in plans]


def record_dataset(
    out_dir: str | Path,
    seqs=(1, 2, 3),
    frames: int = 120,
    seed: int = 0,
    preset: str = "handheld",
    raw_resolution=(640, 512),
    fmt: str = "tumrs",
    **overrides: Any,
) -> list[Path]:
    """Record (or complete) a simulated dataset; the plain entry point of the quick start.

    Args:
        out_dir: root folder; sequences go to ``out_dir/dataset-seqN`` (tumrs, euroc) or
            ``out_dir/<layout.seq_dir>`` (whu).
        seqs, frames, seed, preset, raw_resolution: as in :class:`~src.sim.config.SimConfig`.
        fmt: ``"tumrs"``, ``"whu"``, ``"euroc"``, ``"rosbag1"``, ``"rosbag2"``, ``"mcap"`` or
            ``"gcsv"``.
        **overrides: any other field of :class:`~src.sim.config.SimConfig` (``imu={...}``,
            ``progress=False``...);
            ``layout=`` (whu only) a layout mapping / YAML path (default ``conf/data/whu.yaml``);
            ``replay=`` the :class:`~src.sim.trajectory.GyroLog` of ``motion={"gyro_log": ...}``.

    Returns:
        The sequence folders, in ``seqs`` order. Idempotent: finished frames are not redone.
    """
    layout = overrides.pop("layout", None)
    replay = overrides.pop("replay", None)
    settings: Mapping[str, Any] = dict(
        out_dir=str(out_dir),
        seqs=list(seqs) if not isinstance(seqs, int) else [seqs],
        frames=frames,
        seed=seed,
        preset=preset,
        raw_resolution=list(raw_resolution),
        format=fmt,
        **overrides,
    )
    return record(SimConfig.from_mapping(settings), layout, replay)
