"""Benchmark ``target=correct``: frames/s of the correction, every method, in one run.

Networks, at the network size ``size`` (320 x 256), on a simulated EuRoC recording (``raw_dir``,
640 x 512, recorded when absent), through the real pipeline of ``python -m src.correct``
(``src.inference.stream.correct_recording``: reading and PNG writing in worker threads) into a
fresh folder, after an untimed warm-up run of ``warmup_frames`` frames:

- ``torch`` / ``onnx``: ``method=network`` with the paper's networks (random-weight ResNet-34
  RsPoseNet with the full IMU + RsDepthNet) in PyTorch / exported to ONNX (onnxruntime);
- ``onnx_int8``: the paper's networks exported with their convolutions quantised to int8
  (static, calibrated on ``calibration_frames`` of the recording, :func:`int8_onnx`) and
  graph-optimised; ``onnx_int8_accuracy``: their EPE against the simulator's truth beside the
  float ONNX networks' on the first ``accuracy_frames`` frames, and the int8 flow's distance
  from the float flow (:func:`int8_accuracy`; the weights are random, as in every run here);
- ``fast_torch`` / ``fast_onnx``: the fast variant (``src.models.components.fastnet``:
  FastRsPoseNet + FastDepthNet, random weights), ``fast_onnx`` exported, graph-optimised by
  onnxruntime and, with ``fast_int8``, its convolutions quantised to int8 (calibrated on the
  recording's own frames);
- ``imu_window`` / ``imu_window_fast``: ``method=network`` with the IMU-window model
  (ImuWindowPoseNet, +-0.5 s at 200 Hz, fed its window from the recording) and RsDepthNet /
  FastDepthNet, PyTorch; ``network_size_gyro``: ``method=gyro`` through the same call at the same
  size and thread count, their baseline (``imu_window_x_network_size_gyro``);
- baselines in the same run: ``networks_alone`` / ``fast_networks_alone`` (the two networks'
  forward passes on in-memory batches of ``alone_batch``, PyTorch); ``<run>/x_networks_alone`` is
  the end-to-end rate over the networks' combined rate ``1 / (1 / depth + 1 / pose)``;
- all of them at ``threads`` (torch and onnxruntime) and again at each of ``thread_variants``
  (``<run>_threads<N>``, ``networks_alone_threads<N>``): on a shared machine one thread per
  process can beat two.

``method=gyro`` (``src.inference.gyro_remap``), in and out at each size of ``gyro_sizes``
(640 x 512: the ``raw_dir`` recording; 1920 x 1080: the central 1080 rows of a 1920 x 1536
simulated recording, ``hd_dir``, with the camera's principal point and the frame stamps moved
to the crop), its frames looped ``passes`` times, ``gyro_threads`` torch threads:

- ``gyro_<W>x<H>/fps/correction``: the correction alone on decoded frames in memory (row IMU,
  rotations, the fixed point at the nodes, the map and its ``cv2.remap``), one thread;
- ``gyro_<W>x<H>/fps/decode_encode``: decoding the input MP4 and encoding the frames again
  (H.264 by PyAV, ``video``), no correction: the baseline;
- ``gyro_<W>x<H>/fps/total``: MP4 -> decode -> correct -> encode -> MP4, the three stages in
  flight at once (decoder and encoder threads, bounded queues); ``x_decode_encode`` is its ratio
  to the baseline: the MP4 ends are the benchmark's own (PyAV) around the same correction call,
  the floor of what a streaming MP4 -> MP4 tool reaches;
- ``gyro_<W>x<H>/src_correct/fps/total``: the user's command, ``python -m src.correct
  input=<mp4 + .gcsv> method=gyro export=video`` in its own process (:func:`src_correct_video`):
  decode, correct, PNG frames (its resumable output) and the MP4 encoded while it corrects,
  from the first frame read to the MP4 finished; ``fps_wall`` adds the process's start-up and
  model set-up (``src_correct_video: false`` skips it);
- ``bag_<kind>/fps/{total,read,bag_write}`` (``file_runs``: rosbag1, rosbag2, mcap): the same
  command on the ``raw_dir`` recording's settings recorded as a bag, ``export=rosbag`` (a bag of
  its kind with the corrected topic), against its PNG -> PNG run;
- ``gyro_<W>x<H>/src_correct/no_frames``: the same command with ``frames=false`` (the MP4
  alone, no PNG frames); ``gyro_<W>x<H>/src_correct/check``: the seconds of its plausibility
  check (``check=on``) and their share of a 40-frame run at the run's rate (goal <= 10%);
- ``startup`` (``startup: true``): seconds to the ``error:`` line of a missing input and to
  ``--help`` against ``python -c "import torch"`` in the same run (:func:`startup_times`);
- ``gyro_<W>x<H>/fps/forward``: the forward path it replaces (undistorted image, forward flow,
  ``src.correction.correct_image``) on ``forward_frames`` frames; ``x_forward`` the speed-up;
- ``gyro_<W>x<H>/png/fps/*``: ``python -m src.correct``'s own pipeline, PNG folder to PNG
  folder, per stage.

The load average of the machine is recorded at the start and end of every run (``load_avg``):
numbers taken on a busy machine are not idle numbers; the ratios are measured in the same run.
"""

from __future__ import annotations

import dataclasses
import json
import os
import queue
import shutil
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from src.benchmarks.provenance import provenance
from src.data.frames import ImageFiles
from src.data.recording import open_recording
from src.data.undistort import build_undistortion
from src.formats.gcsv import camera_imu_gcsv_text
from src.formats.lens_profile import lens_profile_doc
from src.formats.recording import Recording
from src.formats.sensor import readout_time_s
from src.inference.backends import load_network
from src.inference.gyro_remap import GyroRemap
from src.inference.model_export import export_checkpoint
from src.inference.stream import CorrectOptions, correct_recording, frame_plan
from src.models.checkpoints import save_checkpoint
from src.models.components.fastnet import FastDepthNet, FastRsPoseNet
from src.models.components.imu_window_posenet import ImuWindowPoseNet
from src.models.components.rsdepthnet import RsDepthNet
from src.models.components.rsposenet import RsPoseNet
from src.models.components.velocitynet import VelocityNet
from src.models.depth_module import RsDepthLitModule
from src.models.export import optimize_onnx, quantize_onnx_int8
from src.models.pose_module import RsPoseLitModule
from src.sim import record_dataset
from src.utils.io import atomic_write, save_json_atomic

__all__ = [
    "VideoWriter",
    "crop_rows",
    "fast_checkpoints",
    "imu_window_checkpoints",
    "networks_alone",
    "random_checkpoints",
    "run",
    "src_correct_bags",
    "src_correct_run",
    "src_correct_video",
    "stream_frames",
    "write_video_recording",
]

_PHASES = [{"loss": "pose", "epochs": 1, "lr": 1e-4}]  # never trained: hyper-parameters only


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def random_checkpoints(
    folder: Path, camera: dict[str, Any], backbone: str, velocity: bool = False
) -> dict[str, Path]:
    """Random-weight checkpoints (``pose``: RsPoseNet with the full IMU, ``depth``: RsDepthNet,
    and with ``velocity`` ``smarsc``: VelocityNet) whose input camera is ``camera``."""
    torch.manual_seed(0)
    modules = {
        "pose": RsPoseLitModule(RsPoseNet(backbone, None, "full", lstm_init_scale=0.03), _PHASES),
        "depth": RsDepthLitModule(RsDepthNet()),
    }
    if velocity:
        modules["smarsc"] = RsPoseLitModule(VelocityNet(backbone, None), _PHASES, sensors="none")
    return {k: save_checkpoint(folder / f"{k}.ckpt", m, camera) for k, m in modules.items()}


def fast_checkpoints(folder: Path, camera: dict[str, Any]) -> dict[str, Path]:
    """Random-weight checkpoints of the fast variant (``pose``: FastRsPoseNet with the full IMU,
    ``depth``: FastDepthNet) whose input camera is ``camera``. The pose network's residual head
    starts at zero; it is given small random weights here, so that every layer computes."""
    torch.manual_seed(0)
    pose = FastRsPoseNet("full")
    with torch.no_grad():
        pose.head.weight.normal_(0.0, 0.01)
    modules = {"pose": RsPoseLitModule(pose, _PHASES), "depth": RsDepthLitModule(FastDepthNet())}
    return {k: save_checkpoint(folder / f"fast_{k}.ckpt", m, camera) for k, m in modules.items()}


def imu_window_checkpoints(folder: Path, camera: dict[str, Any]) -> dict[str, Path]:
    """Fresh checkpoints of the IMU-window model (``pose``: ImuWindowPoseNet as
    conf/model/imu_window.yaml builds it, +-0.5 s at 200 Hz; its cost does not depend on its
    weights) with the two depth networks (``depth``: RsDepthNet, ``fast_depth``: FastDepthNet),
    whose input camera is ``camera``."""
    torch.manual_seed(0)
    modules = {
        "pose": RsPoseLitModule(ImuWindowPoseNet(), _PHASES),
        "depth": RsDepthLitModule(RsDepthNet()),
        "fast_depth": RsDepthLitModule(FastDepthNet()),
    }
    return {k: save_checkpoint(folder / f"window_{k}.ckpt", m, camera) for k, m in modules.items()}


def networks_alone(
    depth: torch.nn.Module, pose: torch.nn.Module, size: tuple[int, int], batch: int,
    batches: int, device: torch.device, row_delay_s: float | None = None,
) -> dict[str, float]:  # fmt: skip
    """Images/s of each network's forward pass alone (one warm-up batch first); an IMU-window
    pose network (``Network.imu_window``) gets a window of gravity and small random motion."""
    w, h = size
    g = torch.Generator().manual_seed(0)
    image = torch.rand(batch, 1, h, w, generator=g).to(device)
    imu = (0.1 * torch.randn(batch, h, 6, generator=g)).to(device)
    dt = None if row_delay_s is None else torch.full((batch,), float(row_delay_s), device=device)
    win = None
    if getattr(pose, "imu_window", None) is not None:
        k = len(pose.window_offsets)
        win = torch.zeros(batch, k, 7)
        win[..., :6] = 0.1 * torch.randn(batch, k, 6, generator=g)
        win[..., 4] += 9.81
        win[..., 6] = 1.0
        win = win.to(device)
        dt = torch.full((batch,), float(row_delay_s or 1e-4), device=device)
    out = {}
    k = torch.tensor([[float(w), float(w), (w - 1) / 2, (h - 1) / 2]], device=device)
    calls = (("depth_net", lambda: depth(image, intrinsics=k.expand(batch, 4))),
             ("pose_net", lambda: pose(image, imu, dt, win)))  # fmt: skip
    for name, call in calls:
        with torch.inference_mode():
            call()
            if device.type == "cuda":
                torch.cuda.synchronize(device)
            t0 = time.perf_counter()
            for _ in range(batches):
                call()
            if device.type == "cuda":
                torch.cuda.synchronize(device)
        out[name] = batch * batches / (time.perf_counter() - t0)
    out["combined"] = 1.0 / (1.0 / out["depth_net"] + 1.0 / out["pose_net"])
    return out


def crop_rows(rec: Recording, height: int, folder: Path) -> Recording:
    """The central ``height`` rows of every frame of ``rec`` as a recording of its own: images
    written to ``folder`` (kept when already there), principal point moved up by the rows cut
    above, stamps moved to the crop's first row (``stamp_row=first``: its capture is
    ``offset`` row delays later), readout ``(height - 1)`` row delays."""
    w, h = rec.camera.resolution
    if rec.stamp_row != "first" or not 2 <= height <= h:
        raise ValueError(f"crop_rows: needs stamp_row=first and 2 <= height <= {h}")
    offset = (h - height) // 2
    folder.mkdir(parents=True, exist_ok=True)
    images = []
    for i, path in enumerate(rec.images):
        out = folder / path.name
        if not out.is_file():
            import cv2

            cv2.imwrite(str(out), rec.read_frame(i)[offset : offset + height])
        images.append(out)
    k = np.asarray(rec.camera.intrinsics, dtype=np.float64).copy()
    k[3] -= offset
    camera = dataclasses.replace(rec.camera, intrinsics=k, resolution=(w, height))
    shift = round(offset * float(rec.camera.row_delay_s) * 1e9)
    return dataclasses.replace(
        rec, root=folder, camera=camera, frame_ns=rec.frame_ns + shift, images=images, truth=None,
        frames=ImageFiles(images, (w, height)),
    )  # fmt: skip


class VideoWriter:
    """H.264 (PyAV, ``yuv420p``) writer of grey frames: ``video`` holds ``codec``, ``preset``,
    ``crf`` and ``threads`` (the encoder's threads, 0 = its own choice); ``stamped``: each frame
    presented at the time given with it (whole milliseconds) instead of at ``1 / fps`` steps."""

    def __init__(
        self,
        path: Path,
        size: tuple[int, int],
        fps: float,
        video: dict[str, Any],
        stamped: bool = False,
    ):
        import av

        self._av = av
        self.container = av.open(str(path), "w")
        self.stream = self.container.add_stream(str(video["codec"]), rate=round(fps))
        self.stream.width, self.stream.height = size
        self.stream.pix_fmt = "yuv420p"
        self.clock = Fraction(1, 1000) if stamped else None
        if self.clock is not None:
            self.stream.time_base = self.stream.codec_context.time_base = self.clock
        self.stream.options = {"preset": str(video["preset"]), "crf": str(video["crf"])}
        self.stream.codec_context.thread_count = int(video["threads"])
        self.frames = 0

    def __call__(self, img: np.ndarray, pts_ms: int | None = None) -> None:
        frame = self._av.VideoFrame.from_ndarray(img, format="gray").reformat(format="yuv420p")
        if self.clock is not None:
            frame.pts, frame.time_base = int(pts_ms), self.clock
        for packet in self.stream.encode(frame):
            self.container.mux(packet)
        self.frames += 1

    def close(self) -> int:
        """Flush and close; returns the frames written."""
        for packet in self.stream.encode():
            self.container.mux(packet)
        self.container.close()
        return self.frames


def read_video(path: Path, threads: int) -> Iterator[np.ndarray]:
    """Grey frames of a video file (PyAV)."""
    import av

    with av.open(str(path)) as inp:
        stream = inp.streams.video[0]
        stream.thread_type = "AUTO"
        stream.codec_context.thread_count = int(threads)
        for frame in inp.decode(stream):
            yield frame.to_ndarray(format="gray")


def stream_frames(
    source: Iterator[np.ndarray],
    process: Callable[[list[np.ndarray], int], list[np.ndarray]],
    sink: Callable[[np.ndarray], None],
    batch: int,
) -> int:
    """``source`` -> ``process(frames, first index)`` in batches -> ``sink``, with decoding
    (``source``) and encoding (``sink``) in their own threads and at most ``2 batch`` frames
    waiting on either side; returns the frames processed."""
    inbox: queue.Queue = queue.Queue(maxsize=2 * batch)
    outbox: queue.Queue = queue.Queue(maxsize=2 * batch)
    errors: list[BaseException] = []
    stop = threading.Event()  # the main thread failed: the decoder stops
    end = object()

    def put(item: object) -> bool:  # False once the main thread has stopped
        while not stop.is_set():
            try:
                inbox.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        try:
            for img in source:
                if not put(img):
                    return
        except BaseException as err:  # handed to the main thread
            errors.append(err)
        put(end)

    def consume() -> None:
        try:
            while (img := outbox.get()) is not end:
                sink(img)
        except BaseException as err:
            errors.append(err)
            while outbox.get() is not end:  # keep the main thread from blocking
                pass

    threads = [threading.Thread(target=produce), threading.Thread(target=consume)]
    for t in threads:
        t.start()
    n, done = 0, False
    try:
        while not done and not errors:
            frames = []
            while len(frames) < batch:
                img = inbox.get()
                if img is end:
                    done = True
                    break
                frames.append(img)
            if frames:
                for out in process(frames, n):
                    outbox.put(out)
                n += len(frames)
    finally:
        stop.set()
        outbox.put(end)
        for t in threads:
            t.join()
    if errors:
        raise errors[0]
    return n


class _Stages:
    """Seconds and frames per stage (the correction's stage names)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.frames: dict[str, int] = {}

    @contextmanager
    def __call__(self, stage: str, frames: int) -> Iterator[None]:
        t0 = time.perf_counter()
        yield
        self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - t0
        self.frames[stage] = self.frames.get(stage, 0) + frames

    def fps(self) -> dict[str, float]:
        return {s: self.frames[s] / t for s, t in self.seconds.items() if t > 0}


def _hd_recording(cfg: DictConfig, work: Path) -> Recording:
    sim = OmegaConf.to_container(cfg.hd_sim, resolve=True)
    raw = Path(cfg.hd_dir)
    seq = record_dataset(raw, seqs=(1,), fmt="euroc", progress=True, **sim)[0]
    height = int(cfg.hd_size[1])
    rec = open_recording(seq)
    if int(cfg.hd_size[0]) != rec.camera.resolution[0]:
        raise ValueError(f"hd_size {list(cfg.hd_size)}: width must be hd_sim's")
    return crop_rows(rec, height, raw / f"crop_{height}")


def _gyro_run(rec: Recording, cfg: DictConfig, work: Path, name: str) -> dict[str, Any]:
    """The ``gyro_<W>x<H>`` measurements (module docstring) on ``rec``, in and out at its size."""
    size = tuple(rec.camera.resolution)
    und = build_undistortion(rec.camera, size)
    opts = CorrectOptions(method="gyro", batch_size=int(cfg.batch_size), progress=False)
    plan = frame_plan(rec, und, opts, needs_imu=True)
    keep = np.nonzero(plan.keep)[0]
    gyro = GyroRemap(rec, und, plan.ref_ns, plan.ref_index, iters=opts.iters)
    raws = [rec.read_frame(i) for i in keep]
    row0 = plan.row0_s[keep]
    n = len(raws)
    order = np.arange(n * int(cfg.passes)) % n
    batch = int(cfg.batch_size)
    out: dict[str, Any] = {"size": f"{size[0]}x{size[1]}", "frames": len(order)}
    out["node_step"] = gyro.remap.step
    fps_video = float(1e9 / np.median(np.diff(rec.frame_ns)))

    def correct(frames: list[np.ndarray], first: int, timer=None) -> list[np.ndarray]:
        idx = order[first : first + len(frames)]
        return gyro.correct_batch(frames, row0[idx], timer)[0]

    load0 = _load()
    correct([raws[i] for i in order[:batch]], 0)  # warm-up
    stages = _Stages()
    t0 = time.perf_counter()
    for j in range(0, len(order), batch):
        correct([raws[i] for i in order[j : j + batch]], j, stages)
    fps = {"correction": len(order) / (time.perf_counter() - t0)}
    fps.update({f"stage_{k}": v for k, v in stages.fps().items()})
    m = min(int(cfg.forward_frames), n)
    rot = gyro.rotations(gyro.row_imu(row0[:m]))
    gyro.forward_correct(raws[:1], rot[:1], opts.iters)  # warm-up
    t0 = time.perf_counter()
    for j in range(0, m, batch):  # the first m frames only (forward_frames < batch_size too)
        gyro.forward_correct(raws[j : min(j + batch, m)], rot[j : j + batch], opts.iters)
    fps["forward"] = m / (time.perf_counter() - t0)
    # MP4 in, MP4 out: the input video is written once (untimed)
    video = dict(OmegaConf.to_container(cfg.video, resolve=True))
    src = work / f"{name}_in.mp4"
    writer = VideoWriter(src, size, fps_video, video)
    for i in order:
        writer(raws[i])
    writer.close()
    written: dict[str, int] = {}

    def run_video(tag: str, process) -> float:
        sink = VideoWriter(work / f"{name}_{tag}.mp4", size, fps_video, video)
        t0 = time.perf_counter()
        stream_frames(read_video(src, int(video["threads"])), process, sink, batch)
        written[tag] = sink.close()
        return written[tag] / (time.perf_counter() - t0)

    fps["decode_encode"] = run_video("copy", lambda frames, first: frames)
    fps["total"] = run_video("corrected", correct)
    if written["corrected"] != len(order):
        raise RuntimeError(f"{name}: {written['corrected']} of {len(order)} frames came through")
    out["fps"] = fps
    out["x_decode_encode"] = fps["total"] / fps["decode_encode"]
    out["x_forward"] = fps["correction"] / fps["forward"]
    out["forward_frames"] = m
    # python -m src.correct's own pipeline: PNG folder -> PNG folder
    warm = dataclasses.replace(opts, max_frames=int(cfg.warmup_frames))
    correct_recording(rec, work / f"{name}_png_warm", und, warm)
    png = correct_recording(rec, work / f"{name}_png", und, opts)
    out["png"] = {"fps": png["fps"], "frames": png["frames_written"]}
    if cfg.src_correct_video:
        out["src_correct"] = src_correct_video(rec, work, name, video)
    out["load_avg"] = {"start": load0, "end": _load()}
    for key, goal in (OmegaConf.to_container(cfg.goals, resolve=True).get(name) or {}).items():
        out.setdefault("goals", {})[key] = {"goal_fps": float(goal), "met": fps[key] >= goal}
    return out


def write_video_recording(rec: Recording, folder: Path, video: dict[str, Any]) -> Path:
    """``rec`` as a camera file: ``<folder>/seq.mp4`` (H.264 with the ``video`` settings of
    :class:`VideoWriter`, its frames presented at their stamps), ``seq.gcsv`` (its IMU in
    Gyroflow's axes, its readout) and ``lens.json`` (its equidistant lens at its size), the
    layout ``python -m src.simulate format=gcsv`` writes and ``src.correct
    input=<folder>/seq.gcsv lens=<folder>/lens.json`` reads; returns the .gcsv. The video's
    clock counts whole milliseconds: both streams are moved by ``frame_ns[0] % 1 ms`` (the
    recording's frames must be whole milliseconds apart), so that they stay in step."""
    cam = rec.camera
    if cam.distortion_model != "equidistant" or cam.T_cam_imu is None or rec.imu is None:
        raise ValueError(f"{rec.root}: an equidistant camera with T_cam_imu and an IMU is needed")
    folder.mkdir(parents=True, exist_ok=True)
    size = tuple(cam.resolution)
    readout = readout_time_s(cam.row_delay_s, size[1])
    fps = float(1e9 / np.median(np.diff(rec.frame_ns)))
    save_json_atomic(folder / "lens.json", lens_profile_doc(
        "src.bench", size, cam.intrinsics, cam.distortion, readout, fps), indent=1)  # fmt: skip
    lag = int(rec.frame_ns[0]) % 1_000_000
    stamps = rec.frame_ns - lag
    if np.any(stamps % 1_000_000):
        raise ValueError(f"{rec.root}: frames not whole milliseconds apart")
    shift = round(cam.timeshift_cam_imu_s * 1e9)  # the log on the video's clock
    text = camera_imu_gcsv_text(rec.imu.ns - shift - lag, rec.imu.gyro, rec.imu.acc,
                                cam.T_cam_imu[:3, :3], readout)  # fmt: skip
    atomic_write(folder / "seq.gcsv", text)
    writer = VideoWriter(folder / "seq.mp4", size, fps, video, stamped=True)
    for i, t in enumerate(stamps):
        writer(rec.read_frame(i), int(t) // 1_000_000)
    writer.close()
    return folder / "seq.gcsv"


def src_correct_run(args: list[str], work: Path, name: str) -> dict[str, Any]:
    """``python -m src.correct method=gyro <args>`` in its own process, as a user runs it, into
    ``<work>/<name>_src_correct``: frames/s from its first frame read to its last output written
    (``fps/total``: summary.json's ``end_to_end``), its stages (``read`` includes the video
    decoding or bag reading, ``encode`` / ``bag_write`` the exports), and the wall clock of the
    whole command, start-up and set-up included (``fps_wall``)."""
    import subprocess
    import sys

    out = work / f"{name}_src_correct"
    cmd = [sys.executable, "-m", "src.correct", *args, f"out_dir={out}", "method=gyro",
           "timing=stated", "progress=false", "extras.print_config=false",
           f"hydra.run.dir={work / (name + '_hydra')}"]  # fmt: skip
    load0 = _load()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=Path(__file__).parents[2])
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    summary = json.loads((out / "summary.json").read_text())
    n = summary["frames_written"]
    check = summary.get("check") or {}
    stream_s = summary["seconds"]["end_to_end"]
    return {
        "command": "python " + " ".join(cmd[1:]),
        "frames": n,
        # the plausibility check (check=on, before the stream): its seconds, and its share of
        # a 40-frame run at this run's rate (stream seconds per frame x 40)
        "check": {
            "seconds": check.get("seconds"),
            "share_of_40_frames": check["seconds"] / (40 * stream_s / n) if check else None,
        },
        "fps": {**summary["fps"], "total": summary["fps"]["end_to_end"]},
        "seconds": summary["seconds"],
        "wall_s": wall,
        "fps_wall": n / wall,
        "threads": summary["threads"],
        "load_avg": {"start": load0, "end": _load()},
    }


def src_correct_video(
    rec: Recording, work: Path, name: str, video: dict[str, Any]
) -> dict[str, Any]:
    """:func:`src_correct_run` with ``export=video`` on ``rec`` written as an MP4 + .gcsv
    (:func:`write_video_recording`, the ``video`` settings of the benchmark's own MP4 input)."""
    log = write_video_recording(rec, work / f"{name}_video", video)
    args = [f"input={log}", f"lens={log.parent / 'lens.json'}", "export=video"]
    out = src_correct_run(args, work, name)
    # the video alone, no PNG frames (frames=false)
    out["no_frames"] = src_correct_run([*args, "frames=false"], work, f"{name}_no_frames")
    return out


def bad_description(folder: Path) -> Path:
    """``folder`` holding a copy of the shipped phone clip's ``recording.yaml`` (its files
    referred to where they are) whose gyro unit (``rpm``) no reader knows: a recording the
    description reader refuses at once."""
    phone = Path(__file__).parents[2] / "samples" / "phone-cc9pro-car"
    folder.mkdir(parents=True, exist_ok=True)
    text = (phone / "recording.yaml").read_text().replace("unit: rad/s", "unit: rpm")
    text = text.replace("frames/", f"{phone}/frames/").replace("file: ", f"file: {phone}/")
    (folder / "recording.yaml").write_text(text)
    return folder


def startup_times(work: Path, repeats: int = 3) -> dict[str, Any]:
    """Seconds (median of ``repeats``) from start to exit of ``python -m src.correct`` refusing
    an input that does not exist (the ``error:`` line), refusing a recording its reader cannot
    read (``reader_error``: the shipped phone clip's description file with a unit it does not
    know), of ``python -m src.correct --help``, and of ``python -c "import torch"``, in the same
    run; the ratios to the torch import (goal: below 1, the error reported before the heavy
    libraries are loaded)."""
    import subprocess
    import sys

    bad = bad_description(work / "startup_bad_description")
    hydra_dir = f"hydra.run.dir={work / 'startup_hydra'}"
    cmds = {
        "input_error": [sys.executable, "-m", "src.correct", f"input={work / 'missing'}",
                        f"out_dir={work / 'never'}", hydra_dir],
        "reader_error": [sys.executable, "-m", "src.correct", f"input={bad}",
                         f"out_dir={work / 'never'}", hydra_dir],
        "help": [sys.executable, "-m", "src.correct", "--help"],
        "import_torch": [sys.executable, "-c", "import torch"],
    }  # fmt: skip
    expected = {"input_error": "error: input=", "reader_error": "unit 'rpm'"}
    seconds: dict[str, list[float]] = {k: [] for k in cmds}
    for _ in range(repeats):
        for key, cmd in cmds.items():  # interleaved: the same load for each
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True,
                                  cwd=Path(__file__).parents[2])  # fmt: skip
            seconds[key].append(time.perf_counter() - t0)
            refused = proc.returncode == 2 and expected.get(key, "") in proc.stderr
            if key in expected and not refused:
                raise RuntimeError(f"{' '.join(cmd)}: expected an input error, got "
                                   f"{proc.returncode}: {proc.stderr[-500:]}")  # fmt: skip
    med = {k: float(np.median(v)) for k, v in seconds.items()}
    return {
        "seconds": med,
        "x_import_torch": {
            k: med[k] / med["import_torch"] for k in ("input_error", "reader_error", "help")
        },
        "repeats": repeats,
        "load_avg": _load(),
    }


def src_correct_bags(cfg: DictConfig, work: Path) -> dict[str, Any]:
    """:func:`src_correct_run` with ``export=rosbag`` on the ``raw_dir`` recording's settings
    recorded as each bag kind of ``file_runs`` (``python -m src.simulate format=<kind>``, into
    ``<raw_dir>_<kind>`` when absent): the bag reading and writing stages of ``src.correct``."""
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    out: dict[str, Any] = {}
    for kind in cfg.file_runs or []:
        raw = Path(f"{cfg.raw_dir}_{kind}")
        seq = record_dataset(raw, seqs=(1,), fmt=str(kind), progress=False, **sim)[0]
        out[f"bag_{kind}"] = src_correct_run([f"input={seq}", "export=rosbag"], work, kind)
    return out


def _network_feeds(rec: Recording, size: tuple[int, int], kind: str, count: int) -> list[dict]:
    """Calibration inputs of an exported network: the recording's first frames in its camera
    (and, for a pose network, their row IMU and row delay)."""
    und = build_undistortion(rec.camera, size)
    opts = CorrectOptions(method="gyro", progress=False)
    plan = frame_plan(rec, und, opts, needs_imu=kind == "pose")
    keep = np.nonzero(plan.keep)[0][:count]
    gyro = GyroRemap(rec, und, plan.ref_ns, 0) if kind == "pose" else None
    feeds = []
    for i in keep:
        image = und.apply(rec.read_frame(i))
        feed = {"image": (image[None, None] / 255.0).astype(np.float32)}
        if gyro is not None:
            feed["imu"] = gyro.row_imu(plan.row0_s[[i]]).numpy().astype(np.float32)
            feed["row_delay_s"] = np.full(1, und.row_delay_s, np.float32)
        feeds.append(feed)
    return feeds


def int8_onnx(
    ckpt: Path, kind: str, rec: Recording, size: tuple[int, int], count: int, work: Path,
    stem: str,
) -> Path:  # fmt: skip
    """``ckpt`` exported to ONNX (``<stem>_plain.onnx``), its convolutions quantised to int8
    (static, calibrated on ``count`` of the recording's frames: ``src.models.export.
    quantize_onnx_int8``) and graph-optimised by onnxruntime: ``work/<stem>.onnx``. The
    calibration inputs are those the exported file takes (a pose network without the gyro prior
    takes no ``row_delay_s``)."""
    import onnx

    plain = work / f"{stem}_plain.onnx"
    export_checkpoint(ckpt, "onnx", plain)
    names = {i.name for i in onnx.load(str(plain), load_external_data=False).graph.input}
    feeds = [{k: v for k, v in f.items() if k in names}
             for f in _network_feeds(rec, size, kind, count)]  # fmt: skip
    quantize_onnx_int8(plain, work / f"{stem}_q.onnx", feeds)
    out = work / f"{stem}.onnx"
    optimize_onnx(work / f"{stem}_q.onnx", out)
    return out


def int8_accuracy(
    rec: Recording, und: Any, files: dict[str, dict[str, Path]], frames: int, batch: int,
    threads: int, work: Path,
) -> dict[str, Any]:  # fmt: skip
    """The int8 networks against the float ones on the same frames: ``python -m src.correct
    score=true``'s scoring (``src.inference.score.TruthScorer``: EPE of the corrected flow
    against the simulator's truth, per network variant of ``files``, ``float`` and ``int8``) and
    the int8 flow's distance from the float flow (px, over the pixels where both are finite).
    The first ``frames`` frames, untimed."""
    from src.inference.score import TruthScorer

    flows: dict[str, np.ndarray] = {}
    out: dict[str, Any] = {"frames": frames}
    for variant, nets_files in files.items():
        nets = {k: load_network(nets_files[k], k, f"{k}_ckpt", threads=threads)
                for k in ("pose", "depth")}  # fmt: skip
        scorer = TruthScorer(rec, und)
        kept: list[np.ndarray] = []
        opts = CorrectOptions(method="network", batch_size=batch, max_frames=frames,
                              progress=False)  # fmt: skip
        correct_recording(rec, work / f"accuracy_{variant}", und, opts, need_all=True,
                          on_frame=[scorer, lambda f, kept=kept: kept.append(f.flow.copy())],
                          **nets)  # fmt: skip
        s = scorer.summary()
        out[variant] = {"epe": s["epe_corrected"], "epe_input": s["epe_input"],
                        "psnr": s["psnr_corrected"], "frames": s["frames"]}  # fmt: skip
        flows[variant] = np.stack(kept)
    a, b = flows["float"], flows["int8"]
    ok = np.isfinite(a).all(-1) & np.isfinite(b).all(-1)
    diff = np.linalg.norm(b - a, axis=-1)[ok]
    out["flow_diff_px"] = {"mean": float(diff.mean()), "p99": float(np.percentile(diff, 99)),
                           "max": float(diff.max())}  # fmt: skip
    out["flow_float_px_mean"] = float(np.linalg.norm(a, axis=-1)[ok].mean())
    out["epe_ratio"] = out["int8"]["epe"] / out["float"]["epe"]
    return out


def _fmt(x: Any, digits: int = 1) -> str:
    return f"{x:.{digits}f}" if isinstance(x, int | float) else "-"


def _row(what: str, fps: Any, goal: Any, load: Any) -> list[str]:
    """One row of the results table: the measurement, its frames/s, its goal and whether it was
    met, the load average."""
    met = "-" if goal is None or fps is None else ("met" if fps >= goal else "MISSED")
    return [what, _fmt(fps), _fmt(goal, 0) if goal else "-", met, str(load)]


# the network runs' labels in the results table, in its order
_NETWORK_LABELS = {"torch": "paper's networks, PyTorch", "onnx": "paper's networks, ONNX",
                   "onnx_int8": "paper's networks, ONNX int8 (convolutions)",
                   "fast_torch": "fast variant, PyTorch", "fast_onnx": "fast variant, ONNX",
                   "imu_window": "IMU-window model + RsDepthNet, PyTorch",
                   "imu_window_fast": "IMU-window model + FastDepthNet, PyTorch"}  # fmt: skip
# the networks-alone baselines' labels
_ALONE_LABELS = (
    ("networks_alone", "paper's"),
    ("fast_networks_alone", "fast"),
    ("imu_window_networks_alone", "IMU-window + RsDepthNet"),
    ("imu_window_fast_networks_alone", "IMU-window + FastDepthNet"),
)


def _gyro_rows(res: dict[str, Any], goal: dict[str, Any]) -> list[list[str]]:
    """The rows of one ``gyro_<W>x<H>`` run: its stages, its ``src.correct`` runs."""
    f, load, size = res["fps"], res["load_avg"], res["size"]
    rows = [
        _row(f"`method=gyro` {size}: correction alone", f["correction"], goal.get("correction"),
             load),
        _row(f"`method=gyro` {size}: MP4 -> MP4 end to end", f["total"], goal.get("total"), load),
        _row(f"`method=gyro` {size}: decode + encode alone (baseline)", f["decode_encode"], None,
             load),
        _row(f"`method=gyro` {size}: forward path (before), correction alone", f["forward"], None,
             load),
        _row(f"`method=gyro` {size}: `src.correct` PNG -> PNG", res["png"]["fps"]["total"], None,
             load),
    ]  # fmt: skip
    if "src_correct" in res:
        sc = res["src_correct"]
        rows.append(_row(f"`method=gyro` {size}: `src.correct` MP4 + .gcsv -> MP4 (export=video), "
                         "stream + encode", sc["fps"]["total"], goal.get("total"),
                         sc["load_avg"]))  # fmt: skip
        rows.append(_row(f"`method=gyro` {size}: the same, wall clock with the process's start-up",
                         sc["fps_wall"], None, sc["load_avg"]))  # fmt: skip
        if "no_frames" in sc:
            nf = sc["no_frames"]
            rows.append(_row(f"`method=gyro` {size}: `src.correct` MP4 + .gcsv -> MP4, "
                             "frames=false (no PNG), stream + encode", nf["fps"]["total"],
                             goal.get("total"), nf["load_avg"]))  # fmt: skip
    return rows


def _bag_rows(kind: str, res: dict[str, Any], resolution: str) -> list[list[str]]:
    """The rows of one ``bag_<kind>`` run: end to end, reading, writing."""
    f, load = res["fps"], res["load_avg"]
    return [
        _row(f"`method=gyro` {resolution}: `src.correct` {kind} -> {kind} (export=rosbag), end to "
             "end", f["total"], None, load),
        _row(f"`method=gyro` {resolution}: {kind}: reading the bag (with the image decoding)",
             f["read"], None, load),
        _row(f"`method=gyro` {resolution}: {kind}: writing the bag", f["bag_write"], None, load),
    ]  # fmt: skip


def _network_rows(results: dict[str, Any], goals: dict[str, Any], suffix: str) -> list[list[str]]:
    """The rows of the network runs at one thread count (``suffix``: ``""`` or
    ``_threads<N>``), their ``method=gyro`` baseline and their networks alone."""
    rows = []
    for name, label in _NETWORK_LABELS.items():
        if name + suffix in results:
            res = results[name + suffix]
            int8 = " int8" if name == "fast_onnx" and results.get("fast_int8") else ""
            what = f"{label}{int8}, {res['threads']} thread{'s' * (res['threads'] > 1)}"
            rows.append(_row(f"`method=network` {results['size']}: {what}, end to end",
                             res["fps"]["total"], goals.get(name), res["load_avg"]))  # fmt: skip
    if "network_size_gyro" + suffix in results:
        res = results["network_size_gyro" + suffix]
        rows.append(_row(f"`method=gyro` {results['size']} (the network runs' call), "
                         f"{res['threads']} thread(s), end to end", res["fps"]["total"], None,
                         res["load_avg"]))  # fmt: skip
    for alone, label in _ALONE_LABELS:
        if alone + suffix in results:
            rows.append(_row(f"{label} networks alone (PyTorch, depth + pose)"
                             f"{suffix.replace('_', ' ')}", results[alone + suffix]["combined"],
                             None, "-"))  # fmt: skip
    return rows


def _gyro_ratios(res: dict[str, Any]) -> list[str]:
    """The ratios of one ``gyro_<W>x<H>`` run: against decode + encode, the forward path, the
    benchmark's own streaming; the plausibility check's share."""
    size = res["size"]
    ratios = [
        f"- `method=gyro` {size}: end to end {res['x_decode_encode']:.2f}x the "
        f"decode + encode alone; correction {res['x_forward']:.1f}x the forward path."
    ]
    if "src_correct" in res:
        sc = res["src_correct"]
        ratios.append(
            f"- `method=gyro` {size}: `src.correct` MP4 -> MP4 "
            f"{sc['fps']['total'] / res['fps']['total']:.2f}x the "
            "benchmark's own streaming MP4 -> MP4 (it also writes the PNG frames)."
        )
        if sc["check"]["seconds"] is not None:
            ratios.append(
                f"- `method=gyro` {size}: the plausibility check (check=on) "
                f"took {sc['check']['seconds']:.3f} s, "
                f"{100 * sc['check']['share_of_40_frames']:.1f}% of a 40-frame run at "
                "this rate (goal <= 10%)."
            )
    return ratios


def _startup_ratio(st: dict[str, Any]) -> str:
    """The start-up line: ``src.correct``'s error lines and ``--help`` against importing torch."""
    s, x = st["seconds"], st["x_import_torch"]
    return (
        f"- start-up: `src.correct` reports a missing input in {s['input_error']:.2f} s "
        f'({x["input_error"]:.2f}x `python -c "import torch"`, {s["import_torch"]:.2f} s), '
        f"a recording its reader refuses in {s['reader_error']:.2f} s "
        f"({x['reader_error']:.2f}x), `--help` in {s['help']:.2f} s ({x['help']:.2f}x; goal "
        "below 1)."
    )


def _ratio_lines(results: dict[str, Any], suffixes: list[str]) -> list[str]:
    """The "Ratios measured in the same run" list, in the order of ``results``' runs."""
    ratios = []
    for name, res in results.items():
        if name.startswith("gyro_") and isinstance(res, dict):
            ratios += _gyro_ratios(res)
        if name.startswith("bag_") and isinstance(res, dict):
            png = (results.get(f"gyro_{results['raw_resolution']}") or {}).get("png")
            if png:
                ratios.append(
                    f"- `src.correct` {name.removeprefix('bag_')} -> bag: "
                    f"{res['fps']['total'] / png['fps']['total']:.2f}x its PNG -> PNG run of "
                    "the same frames."
                )
    for suffix in suffixes:
        for name, label in _NETWORK_LABELS.items():
            if name + suffix in results:
                r = results[name + suffix]
                ratios.append(
                    f"- {label} ({r['threads']} threads): end to end "
                    f"{r['x_networks_alone']:.2f}x its networks alone."
                )
    if "startup" in results:
        ratios.append(_startup_ratio(results["startup"]))
    ratios += _int8_lines(results)
    for key in (
        "onnx_x_torch",
        "onnx_int8_x_onnx",
        "fast_onnx_x_onnx",
        "fast_torch_x_torch",
        "imu_window_x_network_size_gyro",
        "imu_window_fast_x_network_size_gyro",
    ):
        if key in results:
            ratios.append(f"- `{key}`: {results[key]:.2f}")
    return ratios


def write_results(results: dict[str, Any], cfg: DictConfig) -> list[Path]:
    """``realtime.md`` / ``realtime.json`` in ``cfg.results_dir``: every measurement of this run
    with its goal (met / MISSED), the load average, the command, the commit and the machine."""
    out = Path(cfg.results_dir)
    out.mkdir(parents=True, exist_ok=True)
    made = provenance()
    command, commit, machine = made["command"], made["commit"], made["machine"]
    goals = OmegaConf.to_container(cfg.goals, resolve=True)
    rows: list[list[str]] = []
    for name, res in results.items():
        if name.startswith("gyro_") and isinstance(res, dict):
            rows += _gyro_rows(res, goals.get(name) or {})
    for name, res in results.items():
        if name.startswith("bag_") and isinstance(res, dict):
            rows += _bag_rows(name.removeprefix("bag_"), res, results["raw_resolution"])
    suffixes = [""] + [f"_threads{int(t)}" for t in cfg.get("thread_variants") or []]
    for suffix in suffixes:
        rows += _network_rows(results, goals, suffix)
    gpu = machine.get("cuda") or "none on this machine (not measured)"
    lines = [
        "# Real-time correction on a CPU: frames/s of every method",
        "",
        f"Written by `{command}` (commit {commit}) on {machine.get('cpu')} "
        f"({machine.get('cores')} cores); load average {results['load_avg_start']} at the start, "
        f"{results['load_avg_end']} at the end (a busy machine gives lower numbers: retake on an "
        "idle one with the same command). GPU: " + gpu + ".",
        "",
        "`method=gyro`: in and out at each size; MP4 in and out by PyAV (H.264, "
        f"{cfg.video.preset}, crf {cfg.video.crf}) around the correction call; the 1920 x 1080 "
        "recording is the central rows of a simulated 1920 x 1536 one. Networks at "
        f"{results['size']}, {results['threads']} threads, PNG folder to PNG folder "
        "(`src.correct`'s pipeline).",
        "",
        "| measurement | frames/s | goal | | load average (start, end) |",
        "|---|---|---|---|---|",
        *("| " + " | ".join(r) + " |" for r in rows),
        "",
        "Ratios measured in the same run:",
        "",
        *_ratio_lines(results, suffixes),
    ]
    stem = str(cfg.get("results_name") or "realtime")
    md, js = out / f"{stem}.md", out / f"{stem}.json"
    atomic_write(md, "\n".join(lines) + "\n")
    save_json_atomic(js, {"command": command, "commit": commit, "machine": machine,
                          "results": results}, indent=1, default=str)  # fmt: skip
    return [md, js]


# the IMU-window runs: ImuWindowPoseNet with the paper's RsDepthNet / with FastDepthNet
_WINDOW_RUNS = {"imu_window": "depth", "imu_window_fast": "fast_depth"}
# the networks-alone baseline of each network run
_ALONE = {"torch": "networks_alone", "onnx": "networks_alone", "onnx_int8": "networks_alone",
          "fast_torch": "fast_networks_alone", "fast_onnx": "fast_networks_alone",
          **{r: f"{r}_networks_alone" for r in _WINDOW_RUNS}}  # fmt: skip


def _network_size_gyro(
    rec: Recording, und: Any, cfg: DictConfig, dev: torch.device, work: Path, suffix: str
) -> dict[str, Any]:
    """``method=gyro`` through the network runs' call (``correct_recording``, PNG out) at the
    network size, at the network runs' thread count: the baseline of the IMU-window runs."""
    base = dict(method="gyro", batch_size=int(cfg.batch_size), device=str(dev), progress=False)
    warm = CorrectOptions(**base, max_frames=int(cfg.warmup_frames))
    correct_recording(rec, work / f"network_size_gyro{suffix}_warm", und, warm)
    summary = correct_recording(rec, work / f"network_size_gyro{suffix}", und,
                                CorrectOptions(**base))  # fmt: skip
    return {"fps": summary["fps"], "frames": summary["frames_written"],
            "threads": torch.get_num_threads()}  # fmt: skip


def _paper_int8(
    ckpts: dict[str, Path], rec: Recording, size: tuple[int, int], cfg: DictConfig, work: Path,
    files: dict[str, dict[str, Path]], results: dict[str, Any],
) -> dict[str, Path]:  # fmt: skip
    """``onnx_int8``: the paper's networks' int8 files (:func:`int8_onnx`) and, into
    ``results["onnx_int8_accuracy"]``, their EPE against the float ONNX files'
    (:func:`int8_accuracy`, ``accuracy_frames`` frames; the networks' weights are random)."""
    out = {kind: int8_onnx(ckpts[kind], kind, rec, size, int(cfg.calibration_frames), work,
                           f"{kind}_int8") for kind in ("pose", "depth")}  # fmt: skip
    und = build_undistortion(rec.camera, size)
    acc = int8_accuracy(rec, und, {"float": files["onnx"], "int8": out},
                        int(cfg.get("accuracy_frames") or 8), int(cfg.batch_size),
                        int(cfg.threads or torch.get_num_threads()), work)  # fmt: skip
    acc["goal_ratio"] = 1.0 + float(cfg.get("int8_epe_tolerance", 0.05))
    acc["weights"] = "random (the paper's networks untrained, as every run of this bench)"
    results["onnx_int8_accuracy"] = acc
    results["onnx_int8_alone"] = onnx_alone_pairs(
        {"float": files["onnx"], "int8": out}, size, int(cfg.alone_batch),
        int(cfg.alone_batches), int(cfg.get("alone_repeats") or 3),
        int(cfg.threads or torch.get_num_threads()),
    )  # fmt: skip
    return out


def onnx_alone_pairs(
    files: dict[str, dict[str, Path]], size: tuple[int, int], batch: int, batches: int,
    repeats: int, threads: int,
) -> dict[str, Any]:  # fmt: skip
    """The ONNX networks alone (:func:`networks_alone` on onnxruntime sessions of ``threads``
    threads), the ``float`` then the ``int8`` files, ``repeats`` times back to back: each pair's
    combined images/s and ratio, and their medians (the ratio of one pair is at the mercy of the
    machine's other processes)."""
    nets = {v: {k: load_network(f[k], k, k, threads=threads) for k in ("pose", "depth")}
            for v, f in files.items()}  # fmt: skip
    pairs = []
    for _ in range(repeats):
        pair = {v: networks_alone(n["depth"], n["pose"], size, batch, batches,
                                  torch.device("cpu")) for v, n in nets.items()}  # fmt: skip
        pair["ratio"] = pair["int8"]["combined"] / pair["float"]["combined"]
        pairs.append(pair)
    return {
        "threads": threads,
        "pairs": pairs,
        "float": float(np.median([p["float"]["combined"] for p in pairs])),
        "int8": float(np.median([p["int8"]["combined"] for p in pairs])),
        "ratio": float(np.median([p["ratio"] for p in pairs])),
    }


def _int8_lines(results: dict[str, Any]) -> list[str]:
    """The ratio lines of the int8 paper networks' accuracy (``onnx_int8_accuracy``)."""
    acc = results.get("onnx_int8_accuracy")
    if not acc:
        return []
    alone = results.get("onnx_int8_alone")
    lines = []
    if alone:
        each = ", ".join(f"{p['float']['combined']:.2f} / {p['int8']['combined']:.2f} "
                         f"({p['ratio']:.2f}x)" for p in alone["pairs"])  # fmt: skip
        lines.append(
            f"- paper's networks alone in ONNX ({alone['threads']} threads, depth + pose, "
            f"images/s), float / int8 back to back: {each}; medians {alone['float']:.2f} / "
            f"{alone['int8']:.2f}, int8 {alone['ratio']:.2f}x float."
        )
    fl, q, d = acc["float"], acc["int8"], acc["flow_diff_px"]
    within = acc["epe_ratio"] <= acc["goal_ratio"]
    return [
        f"- paper's networks, ONNX int8 against float ONNX on the recording's first "
        f"{acc['frames']} frames (`score=true`'s scoring against the simulator's truth): EPE "
        f"{fl['epe']:.4f} px float, {q['epe']:.4f} px int8 (input {fl['epe_input']:.4f}): "
        f"{acc['epe_ratio']:.4f}x ({'within' if within else 'beyond'} the goal's "
        f"{acc['goal_ratio']:.2f}x); the int8 flow is {d['mean']:.4f} px from the float flow on "
        f"average (99th percentile {d['p99']:.4f}, max {d['max']:.4f}; the float flow's mean "
        f"length {acc['flow_float_px_mean']:.3f} px). The weights are {acc['weights']}: their "
        "flow is far from the truth, so this is how closely int8 follows float on these "
        "networks, NOT the accuracy goal of trained networks (no trained checkpoint of the "
        "paper's networks exists here): the EPE goal is not established by this run.",
        *lines,
    ]


@dataclasses.dataclass(frozen=True)
class _Bench:
    """What every network run of :func:`run` shares: the config, the ``raw_dir`` recording, its
    undistortion to the network size ``size``, the device and the scratch folder."""

    cfg: DictConfig
    rec: Recording
    und: Any
    size: tuple[int, int]
    dev: torch.device
    work: Path

    def alone(self, ckpts: dict[str, Path], row_delay_s: float | None = None) -> dict[str, float]:
        """:func:`networks_alone` of the pose and depth networks of ``ckpts``."""
        nets = {k: load_network(ckpts[k], k, k, device=self.dev) for k in ("pose", "depth")}
        return networks_alone(
            nets["depth"], nets["pose"], self.size, int(self.cfg.alone_batch),
            int(self.cfg.alone_batches), self.dev, row_delay_s=row_delay_s,
        )  # fmt: skip


def _fast_onnx(b: _Bench, ckpts: dict[str, Path]) -> dict[str, Path]:
    """The fast variant exported to ONNX, quantised to int8 with ``fast_int8`` (calibrated on
    the recording's first frames), graph-optimised by onnxruntime."""
    files = {}
    for kind in ("pose", "depth"):
        if b.cfg.fast_int8:
            frames = int(b.cfg.calibration_frames)
            files[kind] = int8_onnx(ckpts[kind], kind, b.rec, b.size, frames, b.work,
                                    f"fast_{kind}")  # fmt: skip
            continue
        plain = b.work / f"fast_{kind}_plain.onnx"
        export_checkpoint(ckpts[kind], "onnx", plain)
        files[kind] = b.work / f"fast_{kind}.onnx"
        optimize_onnx(plain, files[kind])
    return files


def _network_files(b: _Bench, runs: list[str], results: dict[str, Any]) -> dict[str, dict]:
    """The pose and depth network files of each network run of ``runs`` (random checkpoints,
    their exports), each family's networks alone measured into ``results`` on the way."""
    cam = b.und.camera_spec()
    files: dict[str, dict[str, Path]] = {}
    if any(r in runs for r in ("torch", "onnx", "onnx_int8")):
        ckpts = random_checkpoints(b.work, cam, str(b.cfg.backbone))
        results["networks_alone"] = b.alone(ckpts)
        files["torch"] = ckpts
        if "onnx" in runs or "onnx_int8" in runs:
            files["onnx"] = {}
            for kind in ("pose", "depth"):
                files["onnx"][kind] = b.work / f"{kind}.onnx"
                export_checkpoint(ckpts[kind], "onnx", files["onnx"][kind])
        if "onnx_int8" in runs:
            files["onnx_int8"] = _paper_int8(ckpts, b.rec, b.size, b.cfg, b.work, files, results)
    if any(r in runs for r in ("fast_torch", "fast_onnx")):
        ckpts = fast_checkpoints(b.work, cam)
        results["fast_networks_alone"] = b.alone(ckpts, row_delay_s=b.und.row_delay_s)
        files["fast_torch"] = ckpts
        if "fast_onnx" in runs:
            files["fast_onnx"] = _fast_onnx(b, ckpts)
        results["fast_int8"] = bool(b.cfg.fast_int8)
    if any(r in runs for r in _WINDOW_RUNS):
        ckpts = imu_window_checkpoints(b.work, cam)
        for name, depth_key in _WINDOW_RUNS.items():
            if name in runs:
                files[name] = {"pose": ckpts["pose"], "depth": ckpts[depth_key]}
                results[_ALONE[name]] = b.alone(files[name], row_delay_s=b.und.row_delay_s)
    return files


def _network_run(b: _Bench, name: str, suffix: str, files: dict[str, Path], n_threads: int,
                 alone: dict[str, float]) -> dict[str, Any]:  # fmt: skip
    """One network run ``name``: ``method=network`` through ``correct_recording`` (PNG out)
    after a warm-up run, at ``n_threads``; its rate against its networks alone."""
    cfg = b.cfg
    load0 = _load()
    nets = {
        kind: load_network(files[kind], kind, f"{kind}_ckpt", device=b.dev,
                           autocast=cfg.get("autocast"), threads=n_threads)
        for kind in ("pose", "depth")
    }  # fmt: skip
    base = dict(method="network", batch_size=int(cfg.batch_size), device=str(b.dev),
                progress=False)  # fmt: skip
    warm = CorrectOptions(**base, max_frames=int(cfg.warmup_frames))
    correct_recording(b.rec, b.work / f"{name}{suffix}_warm", b.und, warm, **nets)
    summary = correct_recording(
        b.rec, b.work / f"{name}{suffix}", b.und, CorrectOptions(**base), **nets
    )
    fps = summary["fps"]
    out = {
        "fps": fps,
        "frames": summary["frames_written"],
        "threads": torch.get_num_threads(),
        "x_networks_alone": fps["total"] / alone["combined"],
        "load_avg": {"start": load0, "end": _load()},
    }
    goals = OmegaConf.to_container(cfg.goals, resolve=True)
    if name in goals:
        out["goal_fps"] = float(goals[name])
        out["meets_goal"] = bool(fps["total"] >= float(goals[name]))
    return out


def _network_runs(
    b: _Bench, runs: list[str], files: dict[str, dict], run_threads: int, results: dict[str, Any]
) -> None:
    """The network runs (and ``network_size_gyro``) of ``runs`` into ``results`` at
    ``run_threads``, then again at each of ``thread_variants`` (suffix ``_threads<N>``, with the
    networks alone measured again at that count)."""
    variants = [int(run_threads), *(int(t) for t in b.cfg.get("thread_variants") or [])]
    for n_threads in variants:
        suffix = "" if n_threads == run_threads else f"_threads{n_threads}"
        torch.set_num_threads(n_threads)
        if suffix:
            pairs = [("networks_alone", "torch"), ("fast_networks_alone", "fast_torch"),
                     *((_ALONE[r], r) for r in _WINDOW_RUNS)]  # fmt: skip
            for alone, nets_of in pairs:
                if nets_of in files:
                    results[alone + suffix] = b.alone(
                        files[nets_of],
                        row_delay_s=b.und.row_delay_s if nets_of != "torch" else None,
                    )
        for name in runs:
            if name == "gyro":
                continue
            if name == "network_size_gyro":  # method=gyro through the same call and size
                load0 = _load()
                results[name + suffix] = _network_size_gyro(
                    b.rec, b.und, b.cfg, b.dev, b.work, suffix
                )
                results[name + suffix]["load_avg"] = {"start": load0, "end": _load()}
                continue
            alone = results[_ALONE[name] + suffix]
            results[name + suffix] = _network_run(b, name, suffix, files[name], n_threads, alone)
    torch.set_num_threads(run_threads)


def _speed_ratios(results: dict[str, Any]) -> None:
    """``<fast>_x_<slow>``: the end-to-end rate of one network run over another's."""
    ratios = [("onnx", "torch"), ("onnx_int8", "onnx"), ("fast_onnx", "onnx"),
              ("fast_torch", "torch"),
              *((w, "network_size_gyro") for w in _WINDOW_RUNS)]  # fmt: skip
    for fast, slow in ratios:
        if slow in results and fast in results:
            results[f"{fast}_x_{slow}"] = (
                results[fast]["fps"]["total"] / results[slow]["fps"]["total"]
            )


def _gyro_runs(cfg: DictConfig, rec: Recording, work: Path) -> dict[str, Any]:
    """``method=gyro`` at each of ``gyro_sizes`` (the ``raw_dir`` recording or the ``hd_size``
    crop) at ``gyro_threads``, then the bag runs of ``file_runs``."""
    torch.set_num_threads(int(cfg.gyro_threads))
    results: dict[str, Any] = {}
    for w, h in cfg.gyro_sizes:
        name = f"gyro_{int(w)}x{int(h)}"
        if (int(w), int(h)) == tuple(rec.camera.resolution):
            gyro_rec = rec
        elif (int(w), int(h)) == tuple(int(x) for x in cfg.hd_size):
            gyro_rec = _hd_recording(cfg, work)
        else:
            raise ValueError(
                f"gyro_sizes: {w}x{h} is neither the raw_dir recording's size "
                f"{rec.camera.resolution} nor hd_size {list(cfg.hd_size)}"
            )
        results[name] = _gyro_run(gyro_rec, cfg, work, name)
    results.update(src_correct_bags(cfg, work))
    return results


def run(cfg: DictConfig) -> dict[str, Any]:
    """Measure (see the module docstring); returns the numbers, baselines and goals included."""
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    raw = Path(cfg.raw_dir)
    seq = record_dataset(raw, seqs=(1,), fmt="euroc", progress=False, **sim)[0]
    rec = open_recording(seq)
    size = (int(cfg.size[0]), int(cfg.size[1]))
    und = build_undistortion(rec.camera, size)
    dev = torch.device(cfg.device)
    threads = torch.get_num_threads()
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))
    run_threads = torch.get_num_threads()
    results: dict[str, Any] = {
        "size": f"{size[0]}x{size[1]}",
        "frames": len(rec),
        "raw_resolution": f"{rec.camera.resolution[0]}x{rec.camera.resolution[1]}",
        "backbone": cfg.backbone,
        "threads": run_threads,
        "device": str(dev),
        "load_avg_start": _load(),
    }
    work = Path(tempfile.mkdtemp(prefix="bench_correct_"))
    try:
        runs = list(cfg.runs)
        b = _Bench(cfg, rec, und, size, dev, work)
        files = _network_files(b, runs, results)
        _network_runs(b, runs, files, run_threads, results)
        _speed_ratios(results)
        if "gyro" in runs:
            results.update(_gyro_runs(cfg, rec, work))
        if cfg.get("startup", True):
            results["startup"] = startup_times(work, int(cfg.get("startup_repeats", 3)))
        results["load_avg_end"] = _load()
        if cfg.get("results_dir"):
            results["results_files"] = [str(f) for f in write_results(results, cfg)]
    finally:
        shutil.rmtree(work, ignore_errors=True)
        torch.set_num_threads(threads)
    return results
