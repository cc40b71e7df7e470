"""The README's picture: a rolling-shutter frame of the shipped phone clip, the frame
``python -m src.correct ... method=gyro`` made of it, and their difference.

Run from the repository root (about 15 s on 2 CPU cores)::

    python docs/figures/rs_correction.py            # writes docs/figures/rs_correction.png

It corrects ``samples/phone-cc9pro-car`` with the project's own command into a temporary folder,
picks the frame whose
correction moves the image most (the largest mean difference), and writes the three panels side
by side, each at half size, grey, with a caption line naming the frame.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
CLIP = ROOT / "samples" / "phone-cc9pro-car"
OUT = ROOT / "docs" / "figures" / "rs_correction.png"
SCALE = 0.5  # each panel at half the clip's 800 x 600
GAIN = 4.0  # the difference, amplified so that a few grey levels show


def correct(out_dir: Path) -> None:
    """The clip corrected by ``python -m src.correct`` as a user runs it."""
    command = [
        sys.executable, "-m", "src.correct", f"input={CLIP}", "method=gyro",
        f"out_dir={out_dir}", f"hydra.run.dir={out_dir.parent / 'run'}",
    ]  # fmt: skip
    subprocess.run(command, cwd=ROOT, check=True, capture_output=True)


def panels(out_dir: Path) -> tuple[np.ndarray, str]:
    """The three panels of the frame the correction moves most, and its caption."""
    sys.path.insert(0, str(ROOT))  # this checkout's src, as `python -m` from the root sees it
    from src.data.recording import open_recording

    rec = open_recording(CLIP)
    best = None
    for i, ns in enumerate(rec.frame_ns):
        path = out_dir / "frames" / f"{int(ns):019d}.png"
        if not path.is_file():
            continue
        raw = rec.read_frame(i).astype(np.float32)
        fixed = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE).astype(np.float32)
        diff = np.abs(fixed - raw)
        if best is None or diff.mean() > best[0]:
            best = (diff.mean(), i, raw, fixed, diff)
    if best is None:
        raise SystemExit(f"error: {out_dir}/frames: no corrected frame written")
    _, i, raw, fixed, diff = best
    size = (round(raw.shape[1] * SCALE), round(raw.shape[0] * SCALE))
    row = [
        cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        for img in (raw, fixed, 255.0 - np.clip(GAIN * diff, 0, 255))
    ]
    gap = np.full((size[1], 6), 255.0, np.float32)
    image = np.hstack([row[0], gap, row[1], gap, row[2]])
    caption = (
        f"samples/phone-cc9pro-car, frame {i} of {len(rec)}: rolling-shutter input | "
        f"corrected (python -m src.correct method=gyro) | difference x{GAIN:g}"
    )
    return image, caption


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out_dir = Path(tmp) / "corrected"
        correct(out_dir)
        image, caption = panels(out_dir)
    band = np.full((28, image.shape[1]), 255, np.uint8)
    cv2.putText(band, caption, (6, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.45, 0, 1, cv2.LINE_AA)
    figure = np.vstack([image.round().clip(0, 255).astype(np.uint8), band])
    cv2.imwrite(str(OUT), figure, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    print(f"{OUT.relative_to(ROOT)}: {figure.shape[1]} x {figure.shape[0]}, {caption}")


if __name__ == "__main__":
    main()
