"""The task behind ``python -m src.correct``: a configured correction run, start to end.

Opens the recording (any layout, ``src.data.recording``), loads the networks (checkpoint or
exported file, ``src.inference.backends``), fixes the output camera (the networks' input
camera, or an OpenCV undistortion of the user's camera for ``method=gyro``), corrects every frame
(``src.inference.stream``) and writes the outputs (``src.inference.outputs``)
and ``summary.json``.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
import signal
import threading
import time
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from src.data.images import ImageReadError, ImageSizeError
from src.data.imu_window import camera_lever_arm
from src.data.recording import open_input
from src.data.undistort import Undistortion, build_undistortion, default_intrinsics
from src.formats.recording import Recording
from src.formats.sensor import readout_time_s
from src.inference.backends import Network, backend_of, load_network
from src.inference.file_exports import export_files
from src.inference.options import VideoEncoder, check_config, needs_row_delay
from src.inference.outdir import (
    OutDirLock,
    check_ours,
    check_out_dir,
    clear_outputs,
    prepare_out_dir,
)
from src.inference.outputs import (
    EXPORTS,
    SideBySideVideo,
    export_dso,
    export_euroc,
    output_camera,
    write_camera_yaml,
    write_times,
)
from src.inference.stream import (
    CorrectError,
    CorrectOptions,
    FrameError,
    StreamState,
    check_inputs,
    correct_recording,
    frame_channels,
    read_raw_frame,
)
from src.inference.video_export import CorrectedVideo
from src.models.checkpoints import CheckpointError
from src.models.shipped import WEIGHTS_DIR, is_shipped
from src.utils.io import save_json_atomic

log = logging.getLogger(__name__)

__all__ = ["choose_camera", "default_threads", "run_correct", "usable_cores"]

# relative difference beyond which two cameras (or row delays) count as different
_CAMERA_RTOL = 1e-3
_ROW_DELAY_RTOL = 0.05


def _same_camera(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return (a["width"], a["height"]) == (b["width"], b["height"]) and np.allclose(
        a["intrinsics"], b["intrinsics"], rtol=_CAMERA_RTOL, atol=0.0
    )


def choose_camera(
    rec: Recording,
    method: str,
    networks: list[Network],
    size: list[int] | None,
    intrinsics: list[float] | None,
    balance: float,
) -> tuple[tuple[int, int], np.ndarray, str]:
    """The output camera ``((W, H), (4,) intrinsics, why)``.

    ``network`` / ``smarsc``: the networks' input camera (their checkpoints' training camera;
    pose and depth must agree), or ``size`` + ``intrinsics`` given for checkpoints that record
    none. ``gyro``, and networks that serve any camera (``Network.any_camera``: a
    canonical-camera depth network with an IMU-window pose network): ``size`` (default the raw
    resolution) with ``intrinsics`` or OpenCV's undistortion camera (``balance``).
    """
    if networks and all(n.any_camera for n in networks):  # the recording's own camera
        fixed = [n for n in networks if n.kind == "pose" and n.fixed_size]
        if fixed:  # an exported pose network takes its export size's rows only
            net_size = fixed[0].fixed_size
            if size is not None and tuple(size) != net_size:
                raise CorrectError(
                    f"size={list(size)}: {fixed[0].path} was exported at {net_size[0]}x"
                    f"{net_size[1]} (python -m src.export size=[W,H]); leave size unset or "
                    "export it at that size"
                )
            size = list(net_size)
        networks = []
    if networks:
        cams = [(n, n.camera) for n in networks if n.camera]
        for (n1, c1), (n2, c2) in itertools.pairwise(cams):
            if not _same_camera(c1, c2):
                raise CorrectError(
                    f"{n1.path} and {n2.path} were trained on different cameras "
                    f"({c1['width']}x{c1['height']} {c1['intrinsics']} vs "
                    f"{c2['width']}x{c2['height']} {c2['intrinsics']})"
                )
        if cams:
            cam = cams[0][1]
            net_size = (int(cam["width"]), int(cam["height"]))
            if size is not None and tuple(size) != net_size:
                raise CorrectError(
                    f"size={list(size)}: the networks take {net_size[0]}x{net_size[1]} images "
                    f"(the training camera of {cams[0][0].path}); leave size unset"
                )
            if intrinsics is not None:
                log.warning(
                    f"intrinsics={list(intrinsics)} instead of the training camera "
                    f"{cam['intrinsics']} of {cams[0][0].path}: the networks see another camera"
                )
                return net_size, np.asarray(intrinsics, dtype=np.float64), "intrinsics override"
            return net_size, np.asarray(cam["intrinsics"], dtype=np.float64), (
                f"the training camera of {cams[0][0].path.name}"
            )  # fmt: skip
        if size is None or intrinsics is None:
            raise CorrectError(
                f"{networks[0].path}: the checkpoint records no input camera (a checkpoint of "
                "an older run whose training data is not on disk); give size=[W,H] and "
                "intrinsics=[fx,fy,cx,cy] of its training images"
            )
        return tuple(size), np.asarray(intrinsics, dtype=np.float64), "size + intrinsics given"
    out_size = tuple(size) if size is not None else tuple(rec.camera.resolution)
    if intrinsics is not None:
        return out_size, np.asarray(intrinsics, dtype=np.float64), "intrinsics given"
    k = default_intrinsics(rec.camera, out_size, balance)
    return out_size, k, f"OpenCV undistortion of the recording's camera (balance={balance})"


def _describe_camera(rec: Recording, undist: Undistortion, why: str, fixed: bool) -> dict[str, Any]:
    """The output camera and how the recording's camera maps onto it (logged and summarised;
    ``fixed``: the camera is the networks', not chosen for this recording, so a different focal
    length is worth a warning)."""
    raw = rec.camera
    w_raw, h_raw = raw.resolution
    w, h = undist.size
    # the raw focal length at the output size: > 1 means the output magnifies the raw view
    zoom = float(undist.intrinsics[0] / (raw.intrinsics[0] * w / w_raw))
    info = {
        "size": [w, h],
        "intrinsics": [float(x) for x in undist.intrinsics],
        "chosen_by": why,
        "input_resolution": [w_raw, h_raw],
        "input_intrinsics": [float(x) for x in raw.intrinsics],
        "input_distortion": {raw.distortion_model: [float(x) for x in raw.distortion]},
        "focal_scale": zoom,
        "coverage": undist.coverage,
    }
    log.info(
        f"output camera {w}x{h} pinhole fx={undist.intrinsics[0]:.2f} ({why}); the "
        f"{w_raw}x{h_raw} {raw.distortion_model} camera (fx={raw.intrinsics[0]:.2f}) is resized "
        f"to {w}x{h} and undistorted"
    )
    if fixed and abs(zoom - 1.0) > 0.02:
        log.warning(
            f"the output focal length is {zoom:.3f}x the recording's at that size: the output "
            f"shows a {'narrower' if zoom > 1 else 'wider'} field of view than the camera"
        )
    if undist.coverage < 0.99:
        log.warning(
            f"{100 * (1 - undist.coverage):.1f}% of the output pixels lie outside the "
            "recording's field of view (black in the output"
            + (" and the network input)" if fixed else ")")
        )
    return info


def _shipped_defaults(ckpts: dict[str, Any], shipped: str) -> dict[str, Any]:
    """``method=network``: the shipped networks (:mod:`src.models.shipped`) for the checkpoints
    not given, said once (``shipped=offline``: the +-0.5 s IMU-window pose network; ``causal``:
    the past 0.5 s only)."""
    names = {"pose_ckpt": "shipped:pose" + ("_causal" if shipped == "causal" else ""),
             "depth_ckpt": "shipped:depth"}  # fmt: skip
    missing = [k for k, v in ckpts.items() if not v]
    if not missing:
        return ckpts
    out = {**ckpts, **{k: names[k] for k in missing}}
    log.warning(
        "method=network without "
        + " and ".join(f"{k}=" for k in missing)
        + ": using "
        + " and ".join(out[k] for k in missing)
        + f", the networks shipped in {WEIGHTS_DIR} (trained on simulated rigs only: "
        "docs/model-card.md says what they are not for)"
    )
    return out


def _check_first_image(rec: Recording) -> None:
    """Refuse a calibration whose resolution is not the images': the first frame that decodes
    must have the calibration's size (frames that do not decode are the stream's per-frame
    failures, skipped with their reason)."""
    for i in range(len(rec)):
        try:
            read_raw_frame(rec, i)
            return
        except ImageSizeError as err:
            raise CorrectError(f"{err} (calibration: {rec.camera.source})") from None
        except (ImageReadError, FileNotFoundError):
            continue


def _plain(value: Any) -> Any:
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # no affinity masks (macOS, Windows)
        return os.cpu_count() or 1


def default_threads(method: str, backend: str | None, cores: int | None = None) -> int:
    """CPU threads of torch / onnxruntime when ``threads`` is not set (``threads=null``).

    ``method=gyro``: 1 (its tensor work is small; reading, undistorting and PNG writing run in
    their own threads). The networks: one core less than the machine has (at least 1), the last
    core left to the reading and writing threads. Chosen by ``python -m src.bench
    target=threads`` idle and under load (docs/guide/correct.md, "Speed, threads").
    """
    if cores is None:
        cores = usable_cores()
    if method == "gyro":
        return 1
    return max(1, cores - 1)


@contextmanager
def _sigterm_raises() -> Iterator[None]:
    """SIGTERM (``kill``, a scheduler's time limit) ends the run through the same clean-up as an
    error (summary written, temporary files removed), exit code 143."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise SystemExit(128 + signum)

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _status(err: BaseException) -> str:
    if isinstance(err, FrameError):
        return "stopped"
    if isinstance(err, KeyboardInterrupt | SystemExit):
        return "interrupted"
    return "failed"


def correct_config(values: dict[str, Any]) -> DictConfig:
    """A ``src.correct`` config for a library caller, without Hydra: the stream options'
    defaults (``src.inference.options.correct_defaults``), the input keys'
    (``src.data.readers.options``) and conf/correct.yaml's own keys, with ``values`` over them
    (the ``paths``, ``extras`` and ``hydra`` groups are left out; no run folder is made)."""
    from src.data.readers.options import input_defaults
    from src.inference.options import correct_defaults
    from src.utils.app_help import CONF_DIR

    own = OmegaConf.load(CONF_DIR / "correct.yaml")
    own.pop("defaults", None)
    base = OmegaConf.create({**correct_defaults(), **input_defaults()})
    return OmegaConf.merge(base, own, values)


def run_correct(cfg: DictConfig, rec: Recording | None = None) -> dict[str, Any]:
    """Run the correction ``cfg`` (``conf/correct.yaml``) describes; returns the summary (also
    written to ``<out_dir>/summary.json``, on every exit path once frames are being written).
    ``rec``: the recording of ``cfg`` already opened (``src.correct`` opens it before torch is
    imported, so that a bad recording is reported at once); closed here.
    The process's torch thread count is restored afterwards."""
    saved = torch.get_num_threads()
    try:
        return _run_correct(cfg, rec)
    finally:
        torch.set_num_threads(saved)


def _run_correct(cfg: DictConfig, rec: Recording | None = None) -> dict[str, Any]:
    opts = check_config(cfg)
    out = check_out_dir(cfg.out_dir)
    exports = _plain(cfg.export) or []
    exports = [exports] if isinstance(exports, str) else list(exports)
    bad = sorted(set(exports) - set(EXPORTS))
    if bad:
        raise CorrectError(f"export: unknown {bad}, known {list(EXPORTS)}")
    if not cfg.frames and (set(exports) - {"video"} or "video" not in exports):
        raise CorrectError(
            f"frames=false writes no PNG frames: it needs export=video (the only output that "
            f"does not read them), got export={_plain(cfg.export)}"
        )
    if rec is None:
        rec = open_input(cfg, require_row_delay=needs_row_delay(cfg))
    try:
        from src.calibration.timing import apply_timing  # timing=estimate|check (issue 18)

        size_px = _plain(cfg.size)
        rec, timing_info = apply_timing(
            rec, str(cfg.timing), opts.method, _plain(cfg.calibration),
            out_pixels=int(size_px[0]) * int(size_px[1]) if size_px else None,
            progress=opts.progress,
        )  # fmt: skip
        return _correct_opened(cfg, rec, opts, exports, out, timing_info)
    finally:
        rec.close()  # a video or a bag kept open for reading


def _correct_opened(
    cfg: DictConfig,
    rec: Recording,
    opts: CorrectOptions,
    exports: list[str],
    out: Path,
    timing_info: dict[str, Any],
) -> dict[str, Any]:
    cam = rec.camera
    log.info(
        f"{rec.root}: {rec.format} recording, {len(rec)} frames, "
        f"{'no IMU' if rec.imu is None else f'{len(rec.imu.ns)} IMU samples'}"
    )
    log.info(
        f"timing: row delay {cam.row_delay_s * 1e6:.3f} us ({cam.row_delay_source}), readout "
        f"{cam.readout_direction}, camera-IMU offset {cam.timeshift_cam_imu_s * 1e3:+.3f} ms "
        f"({_offset_source(cfg, rec, timing_info)})"
    )
    _check_first_image(rec)
    pose = depth = None
    uses_nets = opts.method in ("network", "smarsc")
    backend = None
    ckpts = {"pose_ckpt": cfg.pose_ckpt, "depth_ckpt": cfg.depth_ckpt}
    if uses_nets:
        if opts.method == "network":  # (check_config refused a smarsc run without both)
            ckpts = _shipped_defaults(ckpts, str(cfg.shipped))
        try:
            backend = (
                "torch" if is_shipped(ckpts["pose_ckpt"])
                else backend_of(Path(ckpts["pose_ckpt"]).expanduser(), str(cfg.backend))
            )  # fmt: skip
        except CheckpointError:
            backend = None  # load_network names the problem
    threads = int(cfg.threads) if cfg.threads is not None else default_threads(opts.method, backend)
    torch.set_num_threads(threads)
    why_threads = "threads=N" if cfg.threads is not None else "threads=null: this method's default"
    lib = "torch" if backend in (None, "torch") else backend
    log.info(f"{threads} CPU thread(s) for {lib} ({why_threads})")
    if uses_nets:
        common = dict(
            backend=str(cfg.backend), device=opts.device, autocast=cfg.autocast, threads=threads
        )
        pose = load_network(ckpts["pose_ckpt"], "pose", "pose_ckpt", **common)
        depth = load_network(ckpts["depth_ckpt"], "depth", "depth_ckpt", **common)
        if opts.method == "smarsc" and not pose.is_velocity:
            raise CorrectError(
                f"method=smarsc needs a VelocityNet checkpoint; pose_ckpt={pose.path} is "
                f"{pose.label} ({pose.net_args.get('_target_')}): use method=network"
            )
        if opts.method == "network" and pose.is_velocity:
            raise CorrectError(
                f"pose_ckpt={pose.path} is a VelocityNet (SMARSC) checkpoint: use method=smarsc"
            )
        if pose.imu_window is not None:
            w = pose.imu_window
            log.info(
                f"pose_ckpt: the IMU window of {w['past_s']:g} s before to {w['future_s']:g} s "
                f"after each frame's first row at {w['rate_hz']:g} Hz ("
                + ("causal: no IMU after the frame" if w["future_s"] == 0 else "offline")
                + "); frames the IMU does not cover for it are skipped"
            )
            if w.get("lever_arm") and rec.camera.T_cam_imu is not None:
                r = camera_lever_arm(rec.camera.T_cam_imu)
                log.info(
                    "pose_ckpt: the window's specific force moved to the camera centre, "
                    f"[{r[0]:+.4f}, {r[1]:+.4f}, {r[2]:+.4f}] m from the IMU in the camera "
                    f"(the translation of T_cam_imu, {rec.camera.source})"
                )
    # refused before out_dir exists: what the method needs, then the gyro's plausibility
    reads_imu = check_inputs(rec, opts, pose, depth)
    # (IMU samples that overlap no frame were refused by check_possible, src.calibration.timing)
    check = _check(cfg, rec, opts) if reads_imu else None
    out_size, k, why = choose_camera(
        rec, opts.method, [n for n in (pose, depth) if n is not None], _plain(cfg.size),
        _plain(cfg.intrinsics), float(cfg.balance),
    )  # fmt: skip
    undist = build_undistortion(rec.camera, out_size, k)
    fixed = pose is not None and not (pose.any_camera and depth.any_camera)
    camera_info = _describe_camera(rec, undist, why, fixed=fixed)
    training_row_delay_s = (pose.camera or {}).get("row_delay_s") if pose is not None else None
    if (
        training_row_delay_s
        and abs(undist.row_delay_s / training_row_delay_s - 1.0) > _ROW_DELAY_RTOL
    ):
        log.warning(
            f"the recording's rows are {undist.row_delay_s * 1e6:.2f} us apart at {out_size[1]} "
            f"rows, the training set's {training_row_delay_s * 1e6:.2f} us: the pose network "
            "was trained on another readout time"
        )
    check_ours(out, overwrite=bool(cfg.overwrite))
    out = prepare_out_dir(out)
    with OutDirLock(out), _sigterm_raises():
        if cfg.overwrite:
            gone = clear_outputs(out)
            if gone:
                log.warning(f"overwrite=true: deleted {gone} of an earlier run in {out}")
        run = _Run(cfg, rec, out, undist, opts, pose, depth, exports)
        run.info = {
            "camera": camera_info,
            "training_row_delay_s": training_row_delay_s,
            "threads": threads,
            "timing": timing_info,
            "check": check,
        }
        return run.go()


class _Run:
    """One run's outputs around the stream: callbacks (video, score), the files written after
    it, the summary on every exit path."""

    def __init__(self, cfg, rec, out, undist, opts, pose, depth, exports) -> None:
        self.cfg, self.rec, self.out, self.undist, self.opts = cfg, rec, out, undist, opts
        self.pose, self.depth, self.exports = pose, depth, exports
        self.state = StreamState()
        self.info: dict[str, Any] = {}
        self.video: SideBySideVideo | None = None
        self.corrected_video: CorrectedVideo | None = None  # export=video
        self.scorer = None
        self.quality = None
        # colour in, colour out; the scores against the simulator's truth and the quality
        # metrics measure grey frames
        self.colour = frame_channels(rec) == 3 and not (cfg.score or cfg.quality)
        if frame_channels(rec) == 3:
            log.info(
                "colour frames: every channel corrected (the networks see grey)"
                if self.colour
                else "colour frames corrected as grey: score=true / quality=true measure grey"
            )

    def go(self) -> dict[str, Any]:
        cfg, rec, out, undist, opts = self.cfg, self.rec, self.out, self.undist, self.opts
        callbacks = []
        if cfg.video:
            self.video = SideBySideVideo(out / "video.mp4", undist.size, _frame_rate(rec))
            callbacks.append(self.video)
        if "video" in self.exports:
            encoder = VideoEncoder(**_plain(cfg.video_encoder))  # crf, preset
            self.corrected_video = CorrectedVideo(out, _frame_rate(rec), encoder)
            callbacks.append(self.corrected_video)
        if cfg.score:
            from src.inference.score import TruthScorer

            self.scorer = TruthScorer(rec, undist)
            callbacks.append(self.scorer)
        if cfg.quality:
            from src.calibration.quality import (
                QualityMeter,  # no-truth quality (docs/calibration.md)
            )

            self.quality = QualityMeter(
                rec, undist, opts.stamp_row or rec.stamp_row, opts.exposure_ms
            )
            callbacks.append(self.quality)
        try:
            correct_recording(
                rec, out, undist, opts, pose=self.pose, depth=self.depth, on_frame=callbacks,
                need_all=self.scorer is not None or self.quality is not None, state=self.state,
                write_frames=bool(cfg.frames), colour=self.colour,
            )  # fmt: skip
        except BaseException as err:
            for video in (self.video, self.corrected_video):
                if video is not None:
                    video.abort()
            if self.state.started:
                self._finish(_status(err), str(err) or type(err).__name__, written={})
            if isinstance(err, OSError):  # a full disk, a folder made read-only: the user's
                raise _write_error(out, err) from err
            raise
        written: dict[str, str] = {}
        result = self.state.result()
        try:
            self._write_outputs(written, result)
        except BaseException as err:  # the frames are on disk; an output after them failed
            for video in (self.video, self.corrected_video):
                if video is not None:
                    video.abort()
            self._finish("incomplete", str(err) or type(err).__name__, written, result)
            if isinstance(err, OSError):
                raise _write_error(out, err) from err
            raise
        considered, on_disk = result["frames_considered"], len(result["out_ns"])
        error = None
        if considered and not on_disk:
            error = f"no frame of {considered} could be corrected"
        elif on_disk < float(opts.min_written) * considered:
            error = (
                f"{on_disk} of {considered} frames corrected ({100 * on_disk / considered:.1f}%), "
                f"fewer than min_written={opts.min_written:g}"
            )
        if error:
            causes = Counter(f["cause"] for f in result["frames_skipped"])
            error += (
                f"; skipped: {dict(causes)} (reasons in {out / 'summary.json'})" if causes else ""
            )
        summary = self._finish("incomplete" if error else "complete", error, written, result)
        if error:
            raise CorrectError(error)
        return summary

    def _write_outputs(self, written: dict[str, str], result: dict[str, Any]) -> None:
        """Close the videos and write the exports after the stream (into ``written``, their
        stages' seconds into ``result``)."""
        rec, out, undist = self.rec, self.out, self.undist
        if self.video is not None and (path := self.video.close()) is not None:
            written["side_by_side"] = str(path)
        if self.corrected_video is not None:
            t0 = time.perf_counter()
            path = self.corrected_video.close()
            if path is not None:
                written["video"] = str(path)
                n, busy = self.corrected_video.frames, self.corrected_video.seconds
                result["seconds"]["encode"] = busy
                result["seconds"]["encode_flush"] = time.perf_counter() - t0
                result["fps"]["encode"] = n / busy if busy > 0 else math.nan
        if "euroc" in self.exports and result["out_ns"]:
            written["euroc"] = str(
                export_euroc(out, result["out_ns"], rec, output_camera(rec, undist),
                             _frame_rate(rec))
            )  # fmt: skip
        if "dso" in self.exports and result["out_ns"]:
            written["dso"] = str(export_dso(out, result["out_ns"], undist))
        written.update(export_files(self.exports, out, result, rec, output_camera(rec, undist)))
        # from the first frame read to the last output written (start-up and models excluded)
        done = time.perf_counter() - self.state.t_start if self.state.t_start else 0.0
        result["seconds"]["end_to_end"] = done
        result["fps"]["end_to_end"] = result["frames_processed"] / done if done > 0 else math.nan

    def _finish(
        self,
        status: str,
        error: str | None,
        written: dict[str, str],
        result: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """Write camera.yaml, times.txt (the frames on disk) and summary.json; log the counts.
        ``result``: the stream's result with the file exports' stages added (default: the
        stream's state now)."""
        rec, out, undist, opts = self.rec, self.out, self.undist, self.opts
        result = self.state.result() if result is None else result
        pose, depth = self.pose, self.depth
        summary = {
            "status": status,
            "error": error,
            "input": str(rec.root),
            "format": rec.format,
            "method": opts.method,
            "checkpoints": {
                "pose": str(pose.path) if pose else None,
                "depth": str(depth.path) if depth else None,
            },
            "backend": pose.backend if pose else None,
            "labels": {"pose": pose.label, "depth": depth.label} if pose else None,
            "imu_window": _window_info(pose),
            "device": opts.device,
            "threads": self.info.get("threads"),
            "channels": 3 if self.colour else 1,
            "frames_total": result["frames_total"],
            "frames_considered": result["frames_considered"],
            "frames_written": result["frames_written"],
            "frames_resumed": result["frames_resumed"],
            "frames_skipped": result["frames_skipped"],
            "fps": result["fps"],
            "seconds": result["seconds"],
            "camera": self.info.get("camera"),
            "check": self.info.get("check"),
            "timing": {
                "stamp_row": result["stamp_row"],
                "ref_row": opts.ref_row,
                "row_delay_s": rec.camera.row_delay_s,
                "row_delay_source": rec.camera.row_delay_source,
                "readout_s": readout_time_s(rec.camera.row_delay_s, rec.camera.resolution[1]),
                "output_row_delay_s": undist.row_delay_s,
                "timeshift_cam_imu_s": rec.camera.timeshift_cam_imu_s,
                "training_row_delay_s": self.info.get("training_row_delay_s"),
                "readout_direction": rec.camera.readout_direction,
                "calibration": self.info.get("timing"),
            },
            "outputs": written,
            "input_info": rec.info,
        }
        if self.scorer is not None:  # the frames on disk only (a run stopped between the two)
            kept = set(result["out_ns"])
            self.scorer.frames = [f for f in self.scorer.frames if f["out_ns"] in kept]
        if self.scorer is not None and self.scorer.frames:
            summary["score"] = self.scorer.summary()
            summary["frames"] = self.scorer.frames
            s = summary["score"]
            log.info(
                f"score over {s['frames']} frames: PSNR {s['psnr_input']:.2f} -> "
                f"{s['psnr_corrected']:.2f} dB, SSIM {s['ssim_input']:.4f} -> "
                f"{s['ssim_corrected']:.4f}, EPE {s['epe_input']:.3f} -> "
                f"{s['epe_corrected']:.3f} px"
            )
        if self.quality is not None and self.quality.pairs:
            summary["quality"] = q = self.quality.summary()
            log.info(
                f"quality over {q['pairs']} frame pairs: gyro residual {q['gyro_residual_px']} "
                f"px (readout 0: {q['gyro_residual_readout0_px']}; "
                f"{q['gyro_residual_gain']['verdict']}), homography residual "
                f"{q['homography_residual_input_px']} -> "
                f"{q['homography_residual_corrected_px']} px "
                f"({q['homography_residual_gain']['verdict']}), epipolar residual "
                f"{q['epipolar_residual_input_px']} -> {q['epipolar_residual_corrected_px']} px "
                f"({q['epipolar_residual_gain']['verdict']})"
            )
        try:
            write_camera_yaml(out / "camera.yaml", output_camera(rec, undist))
            write_times(out / "times.txt", result["out_ns"])
            save_json_atomic(out / "summary.json", _finite(summary), indent=1, sort_keys=True)
        except OSError as err:  # a full disk: said on the console, the run's error kept
            log.error(f"summary.json not written: {_write_error(out, err)}")
        skipped = result["frames_skipped"]
        line = (
            f"{result['frames_written']} frames written, {result['frames_resumed']} already "
            f"there, {len(skipped)} skipped of {result['frames_considered']}; "
            f"{result['fps']['total']:.2f} frames/s -> {out}"
        )
        if status != "complete":
            log.warning(f"{line} (status {status}; summary.json written)")
        elif skipped:
            causes = Counter(f["cause"] for f in skipped)
            log.warning(f"{line}; skipped: {dict(causes)}, reasons in summary.json")
        else:
            log.info(line)
        return summary


def _window_info(pose: Network | None) -> dict[str, Any] | None:
    """The pose network's IMU window for ``summary.json`` (None: it reads none)."""
    if pose is None or pose.imu_window is None:
        return None
    w = dict(pose.imu_window)
    return {**w, "samples": len(pose.window_offsets), "causal": w["future_s"] == 0.0}


def _offset_source(cfg: DictConfig, rec: Recording, timing_info: dict[str, Any]) -> str:
    """Where the camera-IMU time offset came from, for the log."""
    if timing_info.get("mode") == "estimate":
        return "timing=estimate"
    if cfg.timeshift_cam_imu is not None:
        return "timeshift_cam_imu= given"
    if rec.camera.timeshift_cam_imu_s == 0.0:
        return f"none stated in {rec.camera.source}: assumed 0; timing=estimate measures it"
    return f"timeshift_cam_imu of {rec.camera.source}"


def _write_error(out: Path, err: OSError) -> CorrectError:
    """A file of the run that cannot be written (the disk full, no permission) as the user's
    error, naming the file and what to do."""
    where = err.filename or out
    return CorrectError(
        f"cannot write {where} ({err.strerror or err}): free space in (or give another) "
        f"out_dir={out}; a rerun resumes from the frames already written"
    )


def _check(cfg: DictConfig, rec: Recording, opts: CorrectOptions) -> dict[str, Any] | None:
    """``check=on``: the gyro must explain the tracked image motion
    (``src.inference.plausibility``); what was measured, or None (``check=off``)."""
    if {True: "on", False: "off"}.get(cfg.check, cfg.check) == "off":
        return None
    from src.inference.plausibility import check_plausible

    n = len(rec) if opts.max_frames is None else min(len(rec), int(opts.max_frames))
    return check_plausible(rec, opts.stamp_row or rec.stamp_row, opts.exposure_ms, n)


def _frame_rate(rec: Recording) -> float:
    if len(rec) < 2:
        return 20.0
    return float(1e9 / np.median(np.diff(rec.frame_ns)))


def _finite(value: Any) -> Any:
    """JSON-safe: non-finite floats become None, numpy scalars Python numbers."""
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
