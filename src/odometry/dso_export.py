"""Export an image sequence in the layout DSO reads, so that a user with DSO can rerun paper §4.2.

Layout (DSO's README, "dataset format" of ``dso_dataset``)::

    <out>/images/00000.png ...   the frames, in order (DSO sorts the file names)
    <out>/times.txt              one line per frame: "id timestamp[s] exposure[ms]"
    <out>/camera.txt             geometric calibration, pinhole without distortion:
                                     Pinhole fx fy cx cy 0
                                     W H
                                     none
                                     W H
    <out>/README.txt             the command that runs DSO on it

Intrinsics in ``camera.txt``: DSO accepts pixel values (OpenCV convention: pixel centres at
integer coordinates) or values relative to the image size
(DSO tests ``cx < 1 and cy < 1``), which it rescales as ``fx * W``, ``cx * W - 0.5`` (its
pixel-centre convention). ``relative=True``
writes the latter (``fx / W``, ``(cx + 0.5) / W``); both read back to the same camera. The third
line ``none`` keeps the images as they are (already rectified pinhole images); ``crop`` would
make DSO crop to the valid area of an undistortion.

Writers write each file under a temporary name and rename it, so an interrupted export never
leaves a half-written file; finished frames are not rewritten (resumable). A frame given as a PNG
file is linked (or copied) as it is, never decoded and encoded again; its header is checked.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from src.utils.io import link_or_copy, save_png_atomic, save_text_atomic

__all__ = ["export_dso_sequence", "read_dso_camera"]

DSO_COMMAND = (
    "dso_dataset files={out}/images calib={out}/camera.txt mode=1 preset=0 nogui=1 "
    "nolog=0 # mode=1: no photometric calibration"
)


def _png_header(path: Path) -> tuple[tuple[int, int], str]:
    """``(H, W)`` and the Pillow mode of a PNG file, from its header (the pixels stay encoded)."""
    from PIL import Image

    try:
        with Image.open(path) as img:
            if img.format != "PNG":
                raise ValueError(f"{path}: not a PNG file ({img.format})")
            return (img.height, img.width), img.mode
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: frame file missing") from None


def export_dso_sequence(
    out_dir: str | Path,
    images: Iterable[np.ndarray | Path],
    timestamps_s: np.ndarray,
    intrinsics: np.ndarray,
    size: tuple[int, int],
    exposure_ms: np.ndarray | None = None,
    relative: bool = False,
) -> Path:
    """Write a sequence in DSO's dataset layout.

    Args:
        out_dir: target folder (created).
        images: ``n`` ``(H, W)`` uint8 grey images, or the 8-bit grey PNG files holding them
            (linked as they are; any iterable, consumed once).
        timestamps_s: ``(n,)`` frame times in seconds.
        intrinsics: ``(4,)`` pinhole ``fx, fy, cx, cy`` in pixels (OpenCV convention).
        size: ``(W, H)`` of the images.
        exposure_ms: ``(n,)`` exposure times, or None (written as 0: unknown, DSO mode=1 ignores
            it).
        relative: write intrinsics relative to the image size instead of pixels.

    Returns:
        ``out_dir``.
    """
    out = Path(out_dir)
    img_dir = out / "images"
    img_dir.mkdir(parents=True, exist_ok=True)
    stamps = np.asarray(timestamps_s, dtype=np.float64)
    if stamps.ndim != 1:
        raise ValueError(f"export_dso_sequence: timestamps_s must be (n,), got {stamps.shape}")
    expo = np.zeros_like(stamps) if exposure_ms is None else np.asarray(exposure_ms, np.float64)
    if expo.shape != stamps.shape:
        raise ValueError(
            f"export_dso_sequence: exposure_ms {expo.shape} != timestamps {stamps.shape}"
        )
    k = np.asarray(intrinsics, dtype=np.float64)
    if k.shape != (4,) or not np.all(np.isfinite(k)) or min(k[0], k[1]) <= 0:
        raise ValueError(
            f"export_dso_sequence: intrinsics must be finite (fx, fy, cx, cy), got {k}"
        )
    W, H = (int(s) for s in size)
    n = 0
    for n, img in enumerate(images, start=1):
        i = n - 1
        if i >= len(stamps):
            raise ValueError(f"export_dso_sequence: more images than the {len(stamps)} timestamps")
        if isinstance(img, str | Path):
            shape, kind = _png_header(Path(img))
        else:
            shape, kind = img.shape, str(img.dtype)
        if shape != (H, W) or kind not in ("uint8", "L"):
            raise ValueError(
                f"export_dso_sequence: image {i}{f' ({img})' if isinstance(img, Path) else ''} "
                f"must be ({H}, {W}) uint8 grey, got {shape} {kind}"
            )
        path = img_dir / f"{i:05d}.png"
        if path.is_file():
            continue
        if isinstance(img, str | Path):
            link_or_copy(img, path)
        else:
            save_png_atomic(path, img)
    if n != len(stamps):
        raise ValueError(f"export_dso_sequence: {n} images but {len(stamps)} timestamps")
    save_text_atomic(
        out / "times.txt",
        "".join(
            f"{i:05d} {t:.9f} {e:.6f}\n" for i, (t, e) in enumerate(zip(stamps, expo, strict=True))
        ),
    )
    if relative:
        fx, fy, cx, cy = k[0] / W, k[1] / H, (k[2] + 0.5) / W, (k[3] + 0.5) / H
    else:
        fx, fy, cx, cy = k
    save_text_atomic(
        out / "camera.txt",
        f"Pinhole {fx:.10g} {fy:.10g} {cx:.10g} {cy:.10g} 0\n{W} {H}\nnone\n{W} {H}\n",
    )
    save_text_atomic(
        out / "README.txt",
        "DSO (https://github.com/JakobEngel/dso) input exported by src.odometry.dso_export.\n"
        f"Run: {DSO_COMMAND.format(out=out.resolve())}\n",
    )
    return out


def read_dso_camera(path: str | Path) -> tuple[np.ndarray, tuple[int, int], str]:
    """Read a pinhole ``camera.txt`` back as DSO interprets it.

    Returns:
        ``(intrinsics (4,) in pixels (OpenCV convention), (W, H), output mode line)``.
    """
    path = Path(path)
    lines = [ln.split() for ln in path.read_text().splitlines() if ln.strip()]
    if len(lines) < 4 or lines[0][0] != "Pinhole" or len(lines[0]) != 6:
        raise ValueError(f"{path}: not a DSO pinhole camera file (line 1 'Pinhole fx fy cx cy 0')")
    k = np.array([float(v) for v in lines[0][1:5]])
    W, H = int(lines[1][0]), int(lines[1][1])
    if k[2] < 1 and k[3] < 1:  # DSO's test for the relative format
        k = np.array([k[0] * W, k[1] * H, k[2] * W - 0.5, k[3] * H - 0.5])
    return k, (W, H), " ".join(lines[2])
