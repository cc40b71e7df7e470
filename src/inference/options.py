"""The options of ``python -m src.correct`` (and ``python -m src.export``), checked before any
work (issue 31, item 4).

:class:`CorrectOptions` are the stream's settings and :class:`VideoEncoder` ``export=video``'s
(composed into conf/correct.yaml as ``correct_options``, :func:`correct_defaults`);
:class:`ExportOptions` are ``src.export``'s (conf/export.yaml's ``export_options``): each
default has its one home here. :func:`check_config` checks every key of the composed config that
the run reads (types, ranges, choices; the input and ``out_dir`` as paths) before anything is
opened, created or imported that costs time: this module imports only the standard library,
OmegaConf and the light ``src.formats`` / ``src.utils`` modules, so that ``src/correct.py`` reports
a bad option before torch, Lightning or OpenCV are loaded. A refused run creates nothing (no
``out_dir``, no lock).
"""

from __future__ import annotations

import glob
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from src.formats.recording import STAMP_ROWS
from src.formats.sensor import READOUT_DIRECTIONS
from src.models.shipped import is_shipped, shipped_path
from src.utils.errors import InputNotFoundError, UserError

__all__ = [
    "CHECKS",
    "METHODS",
    "ON_BAD_FRAME",
    "REF_ROWS",
    "CorrectError",
    "CorrectOptions",
    "ExportOptions",
    "VideoEncoder",
    "check_config",
    "check_value",
    "correct_defaults",
    "export_options",
    "needs_row_delay",
]

METHODS = ("gyro", "network", "smarsc")
REF_ROWS = ("first", "middle")
# what a frame that cannot be read does to the run: skipped with its reason, or the run stops
ON_BAD_FRAME = ("skip", "stop")
# check=on: the gyro must explain the tracked image motion of a few frame pairs
# (src.inference.plausibility); off: not checked
CHECKS = ("on", "off")
# libx264's presets (export=video's video_encoder.preset, VideoEncoder)
_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower",
            "veryslow", "placebo")  # fmt: skip
_TIMINGS = ("auto", "stated", "estimate", "check")  # src.calibration.timing.TIMINGS
_BACKENDS = ("auto", "torch", "onnx", "torchscript")
_AUTOCAST = (None, "bf16", "fp16")


class CorrectError(UserError):
    """The correction cannot run as configured; the message names the setting or file."""


@dataclass(frozen=True)
class CorrectOptions:
    """Settings of one correction run (conf/correct.yaml).

    Attributes:
        method: one of :data:`METHODS`.
        stamp_row: the frame stamps' row (``src.formats.recording.STAMP_ROWS``); None = the
            layout's default.
        ref_row: one of :data:`REF_ROWS` (``first``: the first-read row, row 0 of a
            top-to-bottom readout, row ``H - 1`` of a bottom-to-top one).
        batch_size: frames per batch.
        iters: fixed-point iterations of the flow inversion.
        max_imu_gap_s: a frame whose readout overlaps a longer gap between IMU samples is
            skipped.
        device: torch device of the geometry and correction (and torch networks).
        exposure_ms: exposure of every frame for ``stamp_row=exposure_start`` when the recording
            lists none.
        max_frames: correct only the first ``max_frames`` frames (None = all).
        progress: show a progress bar.
        on_bad_frame: a frame whose image cannot be read: ``skip`` it (its reason in the
            summary, a warning) or ``stop`` the run there (an error; the frames before it stay).
        min_written: the share of the frames to correct (after ``max_frames``) that must end
            up on disk, else the run ends with an error after writing its summary (0: any;
            a run where no frame at all could be corrected is always an error).
        depth_max_width: a depth network for any camera (``canonical_focal_px``, the shipped
            one) sees the output image resized to at most this many pixels wide, about the
            widths it was trained on (its depth is upsampled back); None: the output size.
    """

    method: str = "gyro"
    stamp_row: str | None = None
    ref_row: str = "first"
    batch_size: int = 4
    iters: int = 4
    max_imu_gap_s: float = 0.05
    device: str = "cpu"
    exposure_ms: float | None = None
    max_frames: int | None = None
    progress: bool = True
    on_bad_frame: str = "skip"
    min_written: float = 0.0
    depth_max_width: int | None = 256

    def validate(self) -> None:
        """Refuse a value of the wrong type, out of range or not one of the choices."""
        check_value("method", self.method, choices=METHODS)
        check_value("stamp_row", self.stamp_row, choices=(None, *STAMP_ROWS))
        check_value("ref_row", self.ref_row, choices=REF_ROWS)
        check_value("batch_size", self.batch_size, int, low=1)
        check_value("iters", self.iters, int, low=1)
        check_value("max_imu_gap_s", self.max_imu_gap_s, float, low=0.0, open_low=True)
        check_value("device", self.device, str)
        check_value("exposure_ms", self.exposure_ms, float, low=0.0, none=True)
        check_value("max_frames", self.max_frames, int, low=1, none=True)
        check_value("progress", self.progress, bool)
        check_value("on_bad_frame", self.on_bad_frame, choices=ON_BAD_FRAME)
        check_value("min_written", self.min_written, float, low=0.0, high=1.0)
        check_value("depth_max_width", self.depth_max_width, int, low=32, none=True)


@dataclass(frozen=True)
class VideoEncoder:
    """``export=video``'s libx264 settings (conf/correct.yaml ``video_encoder``).

    Attributes:
        crf: quality, 0..51 (18 is visually lossless).
        preset: one of libx264's presets; it trades speed for file size (ultrafast: real time at
            1920 x 1080 on 2 cores; veryfast .. slow: smaller files).
    """

    crf: int = 18
    preset: str = "ultrafast"


def correct_defaults() -> dict[str, Any]:
    """The ConfigStore node ``correct_options`` that conf/correct.yaml composes (stored by
    src/correct.py): every :class:`CorrectOptions` field and ``video_encoder``
    (:class:`VideoEncoder`), with their defaults."""
    return {**asdict(CorrectOptions()), "video_encoder": asdict(VideoEncoder())}


@dataclass(frozen=True)
class ExportOptions:
    """Settings of ``python -m src.export`` (conf/export.yaml composes them as
    ``export_options``, stored by src/export.py).

    Attributes:
        ckpt: a pose (RsPoseNet / VelocityNet / ImuWindowPoseNet) or depth (RsDepthNet /
            FastDepthNet) checkpoint.
        format: ``onnx`` | ``torchscript``.
        out: the file to write (None = the checkpoint's path with ``.onnx`` / ``.pt``).
        opset: ONNX opset (None = the newest that the installed onnx and torch's exporter both
            support).
        dynamo: ONNX exporter: False = torch's TorchScript-based exporter (seconds), True = the
            torch.export-based one (tens of seconds; needs onnxscript).
        check_batch: images in the parity check run after the export.
        size: ``[W, H]``: the image size to export a network for any camera at (the shipped
            ones, ``shipped:<name>``, record no training camera): the exported graph takes that
            size only, and ``src.correct`` feeds it that size.
    """

    ckpt: str | None = None
    format: str = "onnx"
    out: str | None = None
    opset: int | None = None
    dynamo: bool = False
    check_batch: int = 2
    size: list[int] | None = None


def export_options(cfg: Any) -> ExportOptions:
    """The :class:`ExportOptions` of a config (a composed ``export.yaml``, or a mapping of some
    of its keys: the others take their defaults)."""
    return ExportOptions(**{f.name: _plain(cfg[f.name]) for f in fields(ExportOptions)
                            if f.name in cfg})  # fmt: skip


_NAMES = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}


def check_value(
    key: str,
    value: Any,
    kind: type | None = None,
    *,
    low: float | None = None,
    high: float | None = None,
    open_low: bool = False,
    none: bool = False,
    choices: tuple | None = None,
) -> None:
    """Refuse ``key=value`` unless it is of ``kind`` (``int`` takes no bool or fraction,
    ``float`` any finite number), inside ``[low, high]`` (``open_low``: ``> low``), None when
    ``none``, or one of ``choices``.

    Raises:
        CorrectError: one line naming the key, the value and what is expected.
    """
    if choices is not None:
        if value not in choices:
            shown = ["null" if c is None else c for c in choices]
            raise CorrectError(f"{key}={_shown(value)}: must be one of {shown}")
        return
    if value is None:
        if none:
            return
        raise CorrectError(f"{key}=null: must be {_NAMES[kind]}")
    ok = isinstance(value, kind) and not (kind is not bool and isinstance(value, bool))
    if kind is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok:
        raise CorrectError(f"{key}={_shown(value)}: must be {_NAMES[kind]}" +
                           (" or null" if none else ""))  # fmt: skip
    below = low is not None and (value <= low if open_low else value < low)
    if below or (high is not None and value > high):
        want = f"{'>' if open_low else '>='} {low:g}" if high is None else f"in [{low:g}, {high:g}]"
        raise CorrectError(f"{key}={_shown(value)}: must be {want}")


def _shown(value: Any) -> str:
    return "null" if value is None else repr(value) if isinstance(value, str) else str(value)


def _plain(value: Any) -> Any:
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def _numbers(key: str, value: Any, count: int, kind: type, positive: int) -> None:
    """``value`` null or a list of ``count`` numbers of ``kind``, the first ``positive`` > 0."""
    if value is None:
        return
    what = f"{count} {'integers' if kind is int else 'numbers'}"
    if not isinstance(value, list | tuple) or len(value) != count:
        raise CorrectError(f"{key}={_shown(value)}: must be a list of {what} (or null)")
    for i, v in enumerate(value):
        check_value(f"{key}[{i}]", v, kind, low=0 if i < positive else None,
                    open_low=i < positive)  # fmt: skip


def check_config(cfg: Any) -> CorrectOptions:
    """Check every option of a composed ``src.correct`` config before any work; returns the
    stream's options. The input must exist and ``out_dir`` must be able to become a folder
    (``src.inference.outdir.check_out_dir`` then checks what is in it).

    Raises:
        CorrectError: the first bad option, one line. InputNotFoundError: ``input`` does not
            exist.
    """
    if not cfg.get("input"):
        raise CorrectError("give input=<recording folder or file>")
    many = _plain(cfg.input)
    if isinstance(many, str) and not Path(many).expanduser().exists() and glob.has_magic(many):
        many = sorted(glob.glob(str(Path(many).expanduser()))) or many
    if not isinstance(many, str):
        raise CorrectError(
            f"input={_shown(_plain(cfg.input))}: one recording per job; for several, one job "
            f"each: python -m src.correct --multirun input={','.join(map(str, many))} "
            "out_dir=<folder> (src/inference/sweep.py)"
            if many
            else f"input={cfg.input}: no file matches"
        )
    if not Path(cfg.input).expanduser().exists():
        raise InputNotFoundError(f"input={cfg.input}: not found")
    if not cfg.get("out_dir"):
        raise CorrectError("give out_dir=<folder for the corrected frames>")
    check_value("out_dir", _plain(cfg.out_dir), str)
    opts = CorrectOptions(**{f.name: _plain(cfg[f.name]) for f in fields(CorrectOptions)})
    opts.validate()
    for key in ("overwrite", "video", "score", "quality", "frames"):
        check_value(key, _plain(cfg.get(key, False)), bool)
    check = _plain(cfg.get("check", "on"))
    check = {True: "on", False: "off"}.get(check, check)  # YAML 1.1 reads on / off as booleans
    check_value("check", check, choices=CHECKS)
    check_value("timing", _plain(cfg.timing), choices=_TIMINGS)
    check_value("backend", _plain(cfg.backend), choices=_BACKENDS)
    check_value("autocast", _plain(cfg.autocast), choices=_AUTOCAST)
    check_value("threads", _plain(cfg.threads), int, low=1, none=True)
    check_value("balance", _plain(cfg.balance), float, low=0.0, high=1.0)
    check_value("row_delay_s", _plain(cfg.row_delay_s), float, low=0.0, none=True)
    check_value("readout_s", _plain(cfg.readout_s), float, low=0.0, none=True)
    check_value("timeshift_cam_imu", _plain(cfg.timeshift_cam_imu), float, none=True)
    check_value("readout_direction", _plain(cfg.readout_direction),
                choices=(None, *READOUT_DIRECTIONS))  # fmt: skip
    _numbers("size", _plain(cfg.size), 2, int, positive=2)
    _numbers("intrinsics", _plain(cfg.intrinsics), 4, float, positive=2)
    enc = _plain(cfg.video_encoder)
    if not isinstance(enc, dict) or set(enc) != {"crf", "preset"}:
        raise CorrectError(f"video_encoder={_shown(enc)}: must be {{crf: <0..51>, preset: ...}}")
    check_value("video_encoder.crf", enc["crf"], int, low=0, high=51)
    check_value("video_encoder.preset", enc["preset"], choices=_PRESETS)
    if not isinstance(_plain(cfg.calibration), dict):
        raise CorrectError(f"calibration={_shown(_plain(cfg.calibration))}: must be a mapping")
    if opts.method in ("network", "smarsc"):
        check_value("shipped", _plain(cfg.shipped), choices=("offline", "causal"))
        for key in ("pose_ckpt", "depth_ckpt"):
            value = cfg.get(key)
            if not value:
                if opts.method == "network":
                    continue  # the shipped network (src.inference.run._shipped_defaults)
                raise CorrectError(f"method={opts.method} needs {key}=<checkpoint or export>")
            if is_shipped(value):
                shipped_path(str(value), key, key.split("_")[0])
            elif not Path(str(value)).expanduser().exists():
                raise InputNotFoundError(f"{key}={value}: not found")
    return opts


def needs_row_delay(cfg: DictConfig) -> bool:
    """Whether the recording must state its readout: every ``timing=`` but ``estimate``."""
    return str(cfg.timing) != "estimate"
