"""Gyroflow lens profiles (``lens=<file.json>``, the ``gyroflow/lens_profiles`` JSON files).

The keys read (the rest is ignored):

- ``calib_dimension`` ``{"w", "h"}``: the image size the lens was calibrated at;
- ``use_opencv_fisheye`` with ``fisheye_params.camera_matrix`` (3 x 3) and
  ``fisheye_params.distortion_coeffs`` (k1..k4): OpenCV's fisheye model, Kalibr's
  ``equidistant``; or ``use_opencv_standard`` with ``calib_params`` (OpenCV's k1, k2, p1, p2[, k3]:
  Kalibr's ``radtan``); a profile of another model (``distortion_model``) is refused;
- ``input_horizontal_stretch`` / ``input_vertical_stretch``: must be 1 (an anamorphic or
  stretched mode is refused);
- ``frame_readout_time`` (ms, first row to last, as our readout rule: docs/conventions.md) of the
  mode the profile was calibrated in, and ``name`` / ``camera_brand`` / ``camera_model`` /
  ``fps`` for the messages.

:func:`read_lens_profile` returns the calibration at ``calib_dimension``; the video reader scales
it to the video's size (``src.data.video.recording``), refusing a video whose aspect ratio differs
from the profile's by more than :data:`MAX_ASPECT_MISMATCH`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from src.formats.recording import RecordingError, check_camera_model

__all__ = [
    "MAX_ASPECT_MISMATCH",
    "LensProfile",
    "check_aspect",
    "lens_profile_doc",
    "read_lens_profile",
]

MAX_ASPECT_MISMATCH = 0.01
"""Largest relative difference between the aspect ratios of a video and its lens profile."""


@dataclass(frozen=True)
class LensProfile:
    """One Gyroflow lens profile (module docstring).

    Attributes:
        path: the file.
        name: its ``name`` (or the file name).
        size: ``(W, H)`` of ``calib_dimension``.
        intrinsics: ``(4,)`` fx, fy, cx, cy at that size.
        distortion_model: ``"equidistant"`` or ``"radtan"``.
        distortion: the coefficients.
        readout_s: ``frame_readout_time`` in seconds, or None.
        fps: the frame rate of the calibrated mode, or None.
    """

    path: Path
    name: str
    size: tuple[int, int]
    intrinsics: np.ndarray
    distortion_model: str
    distortion: np.ndarray
    readout_s: float | None
    fps: float | None

    def describe(self) -> str:
        fps = f"@{self.fps:g} fps" if self.fps else ""
        return f"{self.name} ({self.size[0]}x{self.size[1]}{fps})"


def _matrix(path: Path, key: str, value) -> np.ndarray:
    try:
        K = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        K = np.zeros(0)
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise RecordingError(f"{path}: {key} must be a 3 x 3 camera matrix with fx, fy > 0")
    return np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])


def read_lens_profile(path: str | Path) -> LensProfile:
    """Read a Gyroflow lens profile JSON.

    Raises:
        RecordingError: missing file, not JSON, a missing key, a distortion model OpenCV's
            undistortion of this project does not take, a stretched mode.
    """
    path = Path(path).expanduser()
    if not path.is_file():
        raise RecordingError(f"lens={path}: lens profile not found")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RecordingError(f"lens={path}: not a Gyroflow lens profile (JSON): {err}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("calib_dimension"), dict):
        raise RecordingError(
            f"lens={path}: no calib_dimension {{w, h}}: not a Gyroflow lens profile"
        )
    dim = doc["calib_dimension"]
    try:
        size = (int(dim["w"]), int(dim["h"]))
    except (KeyError, TypeError, ValueError):
        raise RecordingError(f"lens={path}: calib_dimension must hold integers w and h") from None
    if min(size) < 2:
        raise RecordingError(f"lens={path}: calib_dimension {size} is not an image size")
    for key in ("input_horizontal_stretch", "input_vertical_stretch"):
        stretch = doc.get(key, 1.0)
        if stretch not in (None, 0) and abs(float(stretch) - 1.0) > 1e-6:
            raise RecordingError(
                f"lens={path}: {key}={stretch}: stretched (anamorphic) modes are not supported"
            )
    model = doc.get("distortion_model")
    if doc.get("use_opencv_fisheye") or model == "opencv_fisheye":
        params, dist_model = doc.get("fisheye_params") or {}, "equidistant"
        key = "fisheye_params"
    elif doc.get("use_opencv_standard") or model == "opencv_standard":
        params, dist_model = doc.get("calib_params") or {}, "radtan"
        key = "calib_params"
    else:
        raise RecordingError(
            f"lens={path}: distortion model {model!r} is not supported; OpenCV's fisheye "
            "(use_opencv_fisheye) and standard (use_opencv_standard) profiles are"
        )
    k = _matrix(path, f"{key}.camera_matrix", params.get("camera_matrix"))
    coeffs = np.asarray(params.get("distortion_coeffs") or [], dtype=np.float64).reshape(-1)
    if dist_model == "radtan" and len(coeffs) > 5 and not np.any(coeffs[5:]):
        coeffs = coeffs[:5]  # OpenCV's 8- or 14-term vector with the rational terms at 0
    check_camera_model(path, key, dist_model, coeffs)
    if not np.isfinite(coeffs).all():
        raise RecordingError(f"lens={path}: {key}.distortion_coeffs has non-finite values")
    readout = doc.get("frame_readout_time")
    readout_s = None
    if readout not in (None, "", 0, 0.0):
        try:
            readout_s = float(readout) * 1e-3
        except (TypeError, ValueError):
            raise RecordingError(f"lens={path}: frame_readout_time {readout!r} is not ms") from None
        if not (np.isfinite(readout_s) and readout_s > 0):
            raise RecordingError(f"lens={path}: frame_readout_time must be > 0 ms, got {readout}")
    fps = doc.get("fps")
    return LensProfile(
        path=path,
        name=str(doc.get("name") or path.stem),
        size=size,
        intrinsics=k,
        distortion_model=dist_model,
        distortion=coeffs,
        readout_s=readout_s,
        fps=float(fps) if isinstance(fps, int | float) and fps > 0 else None,
    )


def check_aspect(profile: LensProfile, size: tuple[int, int], what: Path) -> None:
    """Refuse a video of ``size`` (W, H) whose aspect ratio differs from the profile's by more
    than :data:`MAX_ASPECT_MISMATCH` (another sensor crop: the profile does not describe it)."""
    a = size[0] / size[1]
    b = profile.size[0] / profile.size[1]
    if abs(a / b - 1.0) > MAX_ASPECT_MISMATCH:
        raise RecordingError(
            f"lens={profile.path}: calibrated at {profile.size[0]}x{profile.size[1]} (aspect "
            f"{b:.4f}), but {what} is {size[0]}x{size[1]} (aspect {a:.4f}, "
            f"{100 * abs(a / b - 1):.1f}% off, more than {100 * MAX_ASPECT_MISMATCH:.0f}%): the "
            "profile is of another sensor mode; use a profile of this mode"
        )


def lens_profile_doc(
    name: str,
    size: tuple[int, int],
    intrinsics: np.ndarray,
    distortion: np.ndarray,
    readout_s: float | None,
    fps: float,
) -> dict:
    """A Gyroflow lens profile (the keys :func:`read_lens_profile` reads) of an equidistant
    (OpenCV fisheye) lens calibrated at ``size``."""
    fx, fy, cx, cy = (float(x) for x in intrinsics)
    return {
        "name": name,
        "calib_dimension": {"w": int(size[0]), "h": int(size[1])},
        "orig_dimension": {"w": int(size[0]), "h": int(size[1])},
        "frame_readout_time": None if readout_s is None else float(readout_s) * 1e3,
        "fps": float(fps),
        "input_horizontal_stretch": 1.0,
        "use_opencv_fisheye": True,
        "fisheye_params": {
            "camera_matrix": [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]],
            "distortion_coeffs": [float(x) for x in distortion],
        },
        "use_opencv_standard": False,
    }
