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
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from src.data.prepare.images import ImageReadError, read_gray
from src.data.recording import open_recording
from src.data.undistort import Undistortion, build_undistortion, default_intrinsics
from src.formats.recording import Recording
from src.inference.backends import Network, load_network
from src.inference.outputs import (
    EXPORTS,
    SideBySideVideo,
    export_dso,
    export_euroc,
    output_camera,
    write_camera_yaml,
    write_times,
)
from src.inference.stream import CorrectError, CorrectOptions, correct_recording
from src.utils.io import save_json_atomic

log = logging.getLogger(__name__)

__all__ = ["choose_camera", "run_correct"]

# relative difference beyond which two cameras (or row delays) count as different
_CAMERA_RTOL = 1e-3
_ROW_DT_RTOL = 0.05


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
    none. ``gyro``: ``size`` (default the raw resolution) with ``intrinsics`` or OpenCV's
    undistortion camera (``balance``).
    """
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
            "recording's field of view (black in the network input and the output)"
        )
    return info


def _check_first_image(rec: Recording) -> None:
    try:
        read_gray(rec.images[0], tuple(rec.camera.resolution))
    except (ImageReadError, FileNotFoundError) as err:
        raise CorrectError(f"{err} ({rec.camera.source})") from None


def _plain(value: Any) -> Any:
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def run_correct(cfg: DictConfig) -> dict[str, Any]:
    """Run the correction ``cfg`` (``conf/correct.yaml``) describes; returns the summary (also
    written to ``<out_dir>/summary.json``)."""
    if not cfg.get("input"):
        raise CorrectError("give input=<recording folder>")
    if not cfg.get("out_dir"):
        raise CorrectError("give out_dir=<folder for the corrected frames>")
    exports = _plain(cfg.get("export")) or []
    exports = [exports] if isinstance(exports, str) else list(exports)
    bad = sorted(set(exports) - set(EXPORTS))
    if bad:
        raise CorrectError(f"export: unknown {bad}, known {list(EXPORTS)}")
    opts = CorrectOptions(
        method=str(cfg.method),
        stamp_row=cfg.get("stamp_row"),
        ref_row=str(cfg.get("ref_row", "first")),
        batch_size=int(cfg.get("batch_size", 4)),
        iters=int(cfg.get("iters", 4)),
        max_imu_gap_s=float(cfg.get("max_imu_gap_s", 0.05)),
        device=str(cfg.get("device", "cpu")),
        exposure_ms=cfg.get("exposure_ms"),
        max_frames=cfg.get("max_frames"),
        progress=bool(cfg.get("progress", True)),
    )
    opts.validate()
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))
    elif opts.method == "gyro":
        # its tensor work is small; the reading and PNG-writing threads need the other cores
        # (python -m src.bench target=correct on 2 cores: 137 frames/s with 1 thread, 87 with 2)
        torch.set_num_threads(1)
        log.info("method=gyro: 1 torch thread (threads=null; set threads=N to change it)")
    rec = open_recording(
        cfg.input,
        format=str(cfg.get("format", "auto")),
        calib=cfg.get("calib"),
        camera=str(cfg.get("camera", "cam0")),
        row_delay_s=cfg.get("row_delay_s"),
        readout_s=cfg.get("readout_s"),
        timeshift_cam_imu_s=cfg.get("timeshift_cam_imu"),
        whu_layout=_plain(cfg.get("whu_layout")),
        require_row_delay=str(cfg.get("timing", "auto")) != "estimate",
        readout_direction=cfg.get("readout_direction"),
    )
    from src.calibration.timing import apply_timing  # timing=estimate|check (issue 18)

    size_px = _plain(cfg.get("size"))
    rec, timing_info = apply_timing(
        rec, str(cfg.get("timing", "auto")), opts.method, _plain(cfg.get("calibration")),
        out_pixels=int(size_px[0]) * int(size_px[1]) if size_px else None,
        progress=opts.progress,
    )  # fmt: skip
    log.info(
        f"{rec.root}: {rec.format} recording, {len(rec)} frames, "
        f"{'no IMU' if rec.imu is None else f'{len(rec.imu.ns)} IMU samples'}, row delay "
        f"{rec.camera.row_delay_s * 1e6:.3f} us ({rec.camera.row_delay_source})"
    )
    _check_first_image(rec)
    pose = depth = None
    if opts.method in ("network", "smarsc"):
        for key in ("pose_ckpt", "depth_ckpt"):
            if not cfg.get(key):
                raise CorrectError(f"method={opts.method} needs {key}=<checkpoint or export>")
        common = dict(
            backend=str(cfg.get("backend", "auto")),
            device=opts.device,
            autocast=cfg.get("autocast"),
            threads=cfg.get("threads"),
        )
        pose = load_network(cfg.pose_ckpt, "pose", "pose_ckpt", **common)
        depth = load_network(cfg.depth_ckpt, "depth", "depth_ckpt", **common)
        if opts.method == "smarsc" and not pose.is_velocity:
            raise CorrectError(
                f"method=smarsc needs a VelocityNet checkpoint; pose_ckpt={pose.path} is "
                f"{pose.label} ({pose.net_args.get('_target_')}): use method=network"
            )
        if opts.method == "network" and pose.is_velocity:
            raise CorrectError(
                f"pose_ckpt={pose.path} is a VelocityNet (SMARSC) checkpoint: use method=smarsc"
            )
    size = _plain(cfg.get("size"))
    intrinsics = _plain(cfg.get("intrinsics"))
    out_size, k, why = choose_camera(
        rec, opts.method, [n for n in (pose, depth) if n is not None], size, intrinsics,
        float(cfg.get("balance", 0.0)),
    )  # fmt: skip
    undist = build_undistortion(rec.camera, out_size, k)
    camera_info = _describe_camera(rec, undist, why, fixed=pose is not None)
    trained_dt = (pose.camera or {}).get("row_delay_s") if pose is not None else None
    if trained_dt and abs(undist.row_dt / trained_dt - 1.0) > _ROW_DT_RTOL:
        log.warning(
            f"the recording's rows are {undist.row_dt * 1e6:.2f} us apart at {out_size[1]} "
            f"rows, the training set's {trained_dt * 1e6:.2f} us: the pose network was trained "
            "on another readout time"
        )

    out = Path(cfg.out_dir).expanduser()
    out.mkdir(parents=True, exist_ok=True)
    callbacks = []
    video = None
    if cfg.get("video"):
        video = SideBySideVideo(out / "video.mp4", undist.size, _frame_rate(rec))
        callbacks.append(video)
    scorer = None
    if cfg.get("score"):
        from src.inference.score import TruthScorer
        from src.inference.stream import frame_plan

        ref_ns = frame_plan(rec, undist, opts, needs_imu=False).ref_ns
        scorer = TruthScorer(rec, undist, ref_ns)
        callbacks.append(scorer)
    quality = None
    if cfg.get("quality"):
        from src.calibration.quality import QualityMeter  # no-truth quality (issue 17 item 4)

        quality = QualityMeter(rec, undist, opts.stamp_row or rec.stamp_row, opts.exposure_ms)
        callbacks.append(quality)
    result = correct_recording(
        rec, out, undist, opts, pose=pose, depth=depth, on_frame=callbacks,
        need_all=scorer is not None or quality is not None,
    )  # fmt: skip
    cam_out = output_camera(rec, undist)
    write_camera_yaml(out / "camera.yaml", cam_out)
    write_times(out / "times.txt", result["out_ns"])
    written: dict[str, str] = {}
    if video is not None and (path := video.close()) is not None:
        written["video"] = str(path)
    if "euroc" in exports and result["out_ns"]:
        written["euroc"] = str(export_euroc(out, result["out_ns"], rec, cam_out, _frame_rate(rec)))
    if "dso" in exports and result["out_ns"]:
        written["dso"] = str(export_dso(out, result["out_ns"], undist))
    summary = {
        "input": str(rec.root),
        "format": rec.format,
        "method": opts.method,
        "checkpoints": {
            "pose": str(pose.path) if pose else None,
            "depth": str(depth.path) if depth else None,
        },
        "backend": pose.backend if pose else None,
        "labels": {"pose": pose.label, "depth": depth.label} if pose else None,
        "device": opts.device,
        "frames_total": result["frames_total"],
        "frames_written": result["frames_written"],
        "frames_resumed": result["frames_resumed"],
        "frames_skipped": result["frames_skipped"],
        "fps": result["fps"],
        "seconds": result["seconds"],
        "camera": camera_info,
        "timing": {
            "stamp_row": result["stamp_row"],
            "ref_row": opts.ref_row,
            "row_delay_s": rec.camera.row_delay_s,
            "row_delay_source": rec.camera.row_delay_source,
            "output_row_dt_s": undist.row_dt,
            "timeshift_cam_imu_s": rec.camera.timeshift_cam_imu_s,
            "training_row_dt_s": trained_dt,
            "readout_direction": rec.camera.readout_direction,
            "calibration": timing_info,
        },
        "outputs": written,
    }
    if scorer is not None:
        summary["score"] = scorer.summary()
        summary["frames"] = scorer.frames
        s = summary["score"]
        log.info(
            f"score over {s['frames']} frames: PSNR {s['psnr_input']:.2f} -> "
            f"{s['psnr_corrected']:.2f} dB, SSIM {s['ssim_input']:.4f} -> "
            f"{s['ssim_corrected']:.4f}, EPE {s['epe_input']:.3f} -> {s['epe_corrected']:.3f} px"
        )
    if quality is not None:
        summary["quality"] = q = quality.summary()
        log.info(
            f"quality over {q['pairs']} frame pairs: gyro residual {q['gyro_residual_px']} px "
            f"(readout 0: {q['gyro_residual_readout0_px']}; "
            f"{q['gyro_residual_gain']['verdict']}), homography residual "
            f"{q['homography_residual_input_px']} -> {q['homography_residual_corrected_px']} px "
            f"({q['homography_residual_gain']['verdict']})"
        )
    save_json_atomic(out / "summary.json", _finite(summary), indent=1, sort_keys=True)
    log.info(
        f"{result['frames_written']} frames written, {result['frames_resumed']} already there, "
        f"{len(result['frames_skipped'])} skipped; {result['fps']['total']:.2f} frames/s -> {out}"
    )
    return summary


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
