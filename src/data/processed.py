"""Reader of the processed training set (layout: ``docs/formats.md``).

One sequence folder ``<root>/seqN`` (``seq2`` and ``seq02`` both accepted) holds ``cam1/`` with
per-frame images, GS1 images, depth and flow files plus per-sequence arrays. A folder written by the
authors' scripts and one written by ``python -m src.prepare`` read the same.

:class:`ProcessedSequence` validates the folder when it is opened (every file present, every array
of the right shape) so that a missing or truncated folder fails at once with one message naming what
is missing and the command that makes it, never later inside a DataLoader worker.

:meth:`ProcessedSequence.pack` writes a one-time cache of the per-frame files as three ``.npy``
arrays (images, depth, flow) that training memory-maps: a sample is then a slice, not a PNG decode.

Conventions (from the spec): row pose ``T_v`` maps a point from the camera frame at row ``v``'s time
into the frame at row 0's time, as (tx, ty, tz, rx, ry, rz) with axis-angle rotation; the pose of
pixel (u, v) is ``row_poses[lut[v, u]]``; flow is where an RS pixel lands in GS1 minus its own
position, NaN where unknown; depth is z-depth in the camera frame of the pixel's own row, NaN where
unknown.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from src.formats.processed import (
    CAM_DIR,
    FRAME_FILES,
    META_FILE,
    PACK_DIR,
    SEQ_DIR_RE,
    SEQUENCE_FILES,
    SPEC_FRAME_KINDS,
    LayoutFile,
    frame_file,
)
from src.formats.sensor import (
    TUM_RAW_RESOLUTION,
    TUM_RAW_ROW_DELAY_S,
    TUM_READOUT_S,
    processed_row_delay_s,
)
from src.utils.errors import UserError
from src.utils.io import remove_stray_temps, save_json_atomic, temp_path

__all__ = [
    "PREPARE_HINT",
    "PackedSequence",
    "ProcessedFormatError",
    "ProcessedSequence",
    "find_processed_sequences",
    "open_processed_sequence",
]

PREPARE_HINT = (
    "make it with: python -m src.prepare raw_dir=<raw TUM-RS folder> out_dir=<processed folder>"
)
_log = logging.getLogger(__name__)
# the folders without a prepare_meta.json whose assumed timing has been warned of
_ASSUMED_TIMING: set[Path] = set()
PACK_VERSION = 1


class ProcessedFormatError(UserError):
    """A processed folder is missing, incomplete or malformed; the message names the file."""


def _fail(path: Path | str, what: str) -> ProcessedFormatError:
    return ProcessedFormatError(f"{path}: {what} ({PREPARE_HINT})")


def find_processed_sequences(root: str | Path) -> dict[int, Path]:
    """Every ``seqN`` folder below ``root``, by N (``seq2`` and ``seq02`` both read as 2).

    Raises:
        ProcessedFormatError: ``root`` does not exist, holds no sequence folder, or holds two
            folders for the same N (``seq2`` and ``seq02``).
    """
    root = Path(root)
    if not root.is_dir():
        raise _fail(root, "processed folder does not exist")
    found: dict[int, Path] = {}
    for child in sorted(root.iterdir()):
        m = SEQ_DIR_RE.match(child.name)
        if not m or not child.is_dir():
            continue
        n = int(m.group(1))
        if n in found:
            raise _fail(root, f"two folders for sequence {n}: {found[n].name} and {child.name}")
        found[n] = child
    if not found:
        raise _fail(root, "no sequence folder (seqN/cam1/...) in the processed folder")
    return dict(sorted(found.items()))


def _load_npy(path: Path, spec: LayoutFile, dims: dict[str, int] | None = None) -> np.ndarray:
    """``path`` memory-mapped, checked against the layout's ``spec.shape`` (the fixed sizes and
    the ``dims`` given, e.g. ``{"H": 64, "W": 80}``; other named dimensions are free)."""
    if not path.is_file():
        raise _fail(path, "missing file")
    try:
        arr = np.load(path, mmap_mode="r")
    except (ValueError, OSError) as err:
        raise _fail(path, f"not a readable .npy file ({err})") from err
    want = [d if isinstance(d, int) else (dims or {}).get(d) for d in spec.shape]
    if arr.ndim != len(want) or any(
        w is not None and s != w for s, w in zip(arr.shape, want, strict=True)
    ):
        shown = ", ".join("*" if w is None else str(w) for w in want)
        shown = f"({shown}{',' if len(want) == 1 else ''})"
        raise _fail(path, f"array must have shape {shown}, got {tuple(arr.shape)}")
    return arr


class ProcessedSequence:
    """One processed sequence folder ``<root>/seqN`` (its ``cam1/`` files), lazily loaded.

    Opening checks that every required file is present and every per-sequence array has the shape
    the spec gives; per-frame files are read on demand.

    Attributes:
        root: the sequence folder ``<processed root>/seqN``.
        seq_id: N.
        n_frames: number of frames n (frames are 0..n-1).
        height, width: H, W of the processed images.
        camera: (5,) fx, fy, cx, cy, tx.
        intrinsics: (4,) fx, fy, cx, cy (float64).
        lut: (H, W) int64, raw scan line of each pixel in processed-row units 0..H-1.
        row_poses: (n, H, 6) float64 row poses (tx, ty, tz, rx, ry, rz).
        row_imu: (n, H, 6) float64 row IMU (gx, gy, gz, ax, ay, az) in the cam1 frame.
        pose_w_cam1: (n, 8) float64: original frame index, tx, ty, tz, qx, qy, qz, qw.
    """

    def __init__(self, seq_dir: str | Path, require: tuple[str, ...] = SPEC_FRAME_KINDS) -> None:
        self.root = Path(seq_dir)
        m = SEQ_DIR_RE.match(self.root.name)
        if not m:
            raise _fail(self.root, "a sequence folder must be named seqN (e.g. seq02)")
        self.seq_id = int(m.group(1))
        self.cam_dir = self.root / CAM_DIR
        if not self.cam_dir.is_dir():
            raise _fail(self.cam_dir, "missing folder")
        unknown = set(require) - set(FRAME_FILES)
        if unknown:
            raise ValueError(
                f"require: unknown per-frame folders {sorted(unknown)}, known: {list(FRAME_FILES)}"
            )
        lut = _load_npy(self.file("lut"), SEQUENCE_FILES["lut"])
        self.height, self.width = (int(s) for s in lut.shape)
        dims = {"H": self.height, "W": self.width}
        poses = _load_npy(self.file("row_poses"), SEQUENCE_FILES["row_poses"], dims)
        self.n_frames = int(poses.shape[0])
        if self.n_frames == 0:
            raise _fail(self.file("row_poses"), "holds no frame (n = 0)")
        imu = _load_npy(self.file("row_imu"), SEQUENCE_FILES["row_imu"], dims)
        if imu.shape[0] != self.n_frames:
            raise _fail(
                self.file("row_imu"),
                f"{imu.shape[0]} frames, but {self.file('row_poses').name} has {self.n_frames}",
            )
        _load_npy(self.file("camera"), SEQUENCE_FILES["camera"])
        self._check_pose_txt()
        lut_min, lut_max = int(np.min(lut)), int(np.max(lut))
        if lut_min < 0 or lut_max >= self.height:
            raise _fail(
                self.file("lut"),
                f"scan lines must lie in 0..{self.height - 1}, got {lut_min}..{lut_max}",
            )
        self.required = tuple(require)
        for name in self.required:
            self._check_frame_dir(name)

    # ----------------------------------------------------------------------------- validation
    def _check_pose_txt(self) -> None:
        path = self.file("pose_table")
        columns = SEQUENCE_FILES["pose_table"].shape[1]
        if not path.is_file():
            raise _fail(path, "missing file")
        lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
        if len(lines) != self.n_frames:
            raise _fail(
                path,
                f"{len(lines)} lines, but {self.file('row_poses').name} has {self.n_frames} frames",
            )
        for i, line in enumerate(lines, start=1):
            if len(line.split(",")) != columns:
                raise _fail(
                    f"{path}:{i}", f"must hold {columns} comma-separated values, got {line!r}"
                )

    def _check_frame_dir(self, name: str) -> None:
        folder = self.cam_dir / name
        if not folder.is_dir():
            raise _fail(folder, "missing folder")
        suffix = FRAME_FILES[name].name
        present = {p.name for p in os.scandir(folder)}
        missing = [i for i in range(self.n_frames) if f"{i}{suffix}" not in present]
        if missing:
            shown = ", ".join(f"{i}{suffix}" for i in missing[:5])
            more = f" and {len(missing) - 5} more" if len(missing) > 5 else ""
            raise _fail(folder, f"{len(missing)} of {self.n_frames} frames missing: {shown}{more}")

    def frame_path(self, kind: str, i: int) -> Path:
        """Path of frame ``i``'s file of ``kind`` (a key of
        :data:`src.formats.processed.FRAME_FILES`)."""
        if not 0 <= i < self.n_frames:
            raise IndexError(f"{self.root}: frame {i} out of range 0..{self.n_frames - 1}")
        return self.cam_dir / frame_file(kind, i)

    def file(self, role: str) -> Path:
        """Path of a per-sequence file (a key of :data:`src.formats.processed.SEQUENCE_FILES`)."""
        return self.cam_dir / SEQUENCE_FILES[role].name

    def has_frames(self, kind: str) -> bool:
        """Whether every frame has its file of ``kind`` (e.g. the optional ``flows_rs2gs_cv``)."""
        return all(self.frame_path(kind, i).is_file() for i in range(self.n_frames))

    # ----------------------------------------------------------------------- per-sequence data
    @cached_property
    def camera(self) -> np.ndarray:
        return np.asarray(np.load(self.file("camera")), dtype=np.float64)

    @property
    def intrinsics(self) -> np.ndarray:
        return self.camera[:4].copy()

    @cached_property
    def lut(self) -> np.ndarray:
        return np.asarray(np.load(self.file("lut")), dtype=np.int64)

    @cached_property
    def row_poses(self) -> np.ndarray:
        return np.asarray(np.load(self.file("row_poses")), dtype=np.float64)

    @cached_property
    def row_imu(self) -> np.ndarray:
        return np.asarray(np.load(self.file("row_imu")), dtype=np.float64)

    @cached_property
    def row_delay_s(self) -> float:
        """Seconds between two processed rows (row ``v`` is read at ``t_frame + v * row_delay_s``).

        Read from ``cam1/prepare_meta.json`` (key ``row_delay_s``), which ``python -m src.prepare``,
        the WHU conversion and the synthetic sets write. A folder without that file is the
        authors' processed TUM-RS set: their scripts time rows by the real sensor's
        ``TUM_RAW_ROW_DELAY_S * (1024 - 1) / (H - 1)`` (:mod:`src.formats.sensor`); that is used,
        with a warning naming the folder and the timing assumed (once per folder).

        Raises:
            ProcessedFormatError: the meta file exists but holds no valid ``row_delay_s`` (a
                folder prepared before the key was recorded: rerun the same prepare command,
                which adds it without touching the frames).
        """
        meta = self.meta
        if meta is None:
            row_delay = processed_row_delay_s(
                TUM_RAW_ROW_DELAY_S, TUM_RAW_RESOLUTION[1], self.height
            )
            folder = self.cam_dir.resolve()
            if folder not in _ASSUMED_TIMING:  # said once per folder (and process)
                _ASSUMED_TIMING.add(folder)
                _log.warning(
                    f"{self.cam_dir}: no {META_FILE}, so the timing of its rows is not recorded; "
                    f"assumed the authors' TUM-RS timing: row_delay_s={row_delay * 1e6:.4f} us "
                    f"between processed rows (its {self.height} rows span the real sensor's "
                    f"readout, {TUM_RAW_RESOLUTION[1]} raw rows of "
                    f"{TUM_RAW_ROW_DELAY_S * 1e6:.4f} us: {TUM_READOUT_S * 1e3:.2f} ms); a folder "
                    f"of another camera needs its {META_FILE} ({PREPARE_HINT})"
                )
            return row_delay
        value = meta.get("row_delay_s")
        if not isinstance(value, int | float) or isinstance(value, bool) or not value > 0:
            raise _fail(
                self.cam_dir / META_FILE,
                f"no valid row_delay_s (seconds between processed rows), got {value!r}; a folder "
                "prepared before it was recorded: rerun the same prepare command to add it",
            )
        return float(value)

    @cached_property
    def meta(self) -> dict | None:
        """``cam1/prepare_meta.json`` (the settings the sequence was made with), or None for a
        folder without one (the authors' layout).

        Raises:
            ProcessedFormatError: the file is not a JSON object.
        """
        path = self.cam_dir / META_FILE
        if not path.is_file():
            return None
        try:
            meta = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise _fail(path, f"not valid JSON ({err})") from err
        if not isinstance(meta, dict):
            raise _fail(path, f"must hold a JSON object, got {type(meta).__name__}")
        return meta

    @cached_property
    def pose_w_cam1(self) -> np.ndarray:
        path = self.file("pose_table")
        try:
            return np.loadtxt(path, delimiter=",", dtype=np.float64, ndmin=2)
        except ValueError as err:
            raise _fail(path, f"not a table of numbers ({err})") from err

    # -------------------------------------------------------------------------- per-frame data
    def _read_png(self, kind: str, i: int) -> np.ndarray:
        path = self.frame_path(kind, i)
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise _fail(path, "unreadable image")
        if img.ndim == 3:
            img = cv2.cvtColor(
                img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
            )
        if img.dtype != np.uint8:
            raise _fail(path, f"image must be 8-bit, got {img.dtype}")
        if img.shape != (self.height, self.width):
            raise _fail(
                path,
                f"image must be {self.width}x{self.height} (WxH), "
                f"got {img.shape[1]}x{img.shape[0]}",
            )
        return img

    def _read_npy(self, kind: str, i: int) -> np.ndarray:
        path = self.frame_path(kind, i)
        arr = _load_npy(path, FRAME_FILES[kind], {"H": self.height, "W": self.width})
        return np.asarray(arr, dtype=np.float32)

    def image(self, i: int) -> np.ndarray:
        """RS input image of frame ``i``: (H, W) uint8."""
        return self._read_png("images", i)

    def image_gs(self, i: int) -> np.ndarray:
        """Recovered global-shutter image GS1 of frame ``i``: (H, W) uint8."""
        return self._read_png("images_gs", i)

    def depth(self, i: int) -> np.ndarray:
        """Depth of frame ``i``: (H, W) float32 z-depth of each RS pixel, NaN = unknown."""
        return self._read_npy("depth", i)

    def flow(self, i: int) -> np.ndarray:
        """RS-to-GS1 flow of frame ``i``: (H, W, 2) float32 (du, dv), NaN = unknown."""
        return self._read_npy("flows_rs2gs", i)

    def flow_cv(self, i: int) -> np.ndarray:
        """Constant-velocity RS-to-GS1 flow of frame ``i`` (the project's ``flows_rs2gs_cv``, absent
        from the authors' layout): (H, W, 2) float32 (du, dv), NaN = unknown."""
        return self._read_npy("flows_rs2gs_cv", i)

    # ------------------------------------------------------------------------------ pack cache
    def _source_signature(self) -> str:
        """Hash of the size and mtime of every per-frame source file (changes on any rewrite)."""
        h = hashlib.sha1(f"v{PACK_VERSION} {self.n_frames} {self.height} {self.width}".encode())
        for kind in ("images", "depth", "flows_rs2gs"):
            for i in range(self.n_frames):
                st = self.frame_path(kind, i).stat()
                h.update(f"{st.st_size}:{st.st_mtime_ns};".encode())
        return h.hexdigest()

    def pack(self, cache_dir: str | Path | None = None, progress: bool = True) -> PackedSequence:
        """Memory-mappable arrays of every frame, written once (atomically) and reused after.

        Args:
            cache_dir: folder of the pack files; default ``<seq dir>/cam1/packed/``. Give another
                folder when the processed folder is read-only.
            progress: show a progress bar while packing.

        Returns:
            the :class:`PackedSequence` of the pack files (opened lazily, picklable).
        """
        folder = (
            Path(cache_dir) / self.root.name if cache_dir is not None else self.cam_dir / PACK_DIR
        )
        packed = PackedSequence(folder, self.n_frames, self.height, self.width)
        signature = self._source_signature()
        meta_path = folder / "meta.json"
        if meta_path.is_file() and all(p.is_file() for p in packed.paths.values()):
            try:
                if json.loads(meta_path.read_text()).get("signature") == signature:
                    return packed
            except json.JSONDecodeError:
                pass
        folder.mkdir(parents=True, exist_ok=True)
        n, h, w = self.n_frames, self.height, self.width
        specs = {
            "images": ((n, h, w), np.uint8),
            "depth": ((n, h, w), np.float32),
            "flow": ((n, h, w, 2), np.float32),
        }
        remove_stray_temps(folder, recursive=False)
        tmp = {k: temp_path(packed.paths[k]) for k in specs}
        arrays = {
            k: np.lib.format.open_memmap(tmp[k], mode="w+", dtype=dt, shape=sh)
            for k, (sh, dt) in specs.items()
        }
        for i in tqdm(
            range(n), desc=f"packing {self.root.name}", disable=not progress, leave=False
        ):
            arrays["images"][i] = self.image(i)
            arrays["depth"][i] = self.depth(i)
            arrays["flow"][i] = self.flow(i)
        for k, arr in arrays.items():
            arr.flush()
            del arr
            os.replace(tmp[k], packed.paths[k])
        arrays.clear()
        meta = {"signature": signature, "version": PACK_VERSION, "n": n, "height": h, "width": w}
        save_json_atomic(meta_path, meta)
        return packed

    def __repr__(self) -> str:
        size = f"{self.height}x{self.width}"
        return f"ProcessedSequence({str(self.root)!r}, n_frames={self.n_frames}, HxW={size})"


class PackedSequence:
    """The pack files of one sequence, memory-mapped on first use (picklable: maps are not sent).

    Arrays: ``images`` (n, H, W) uint8, ``depth`` (n, H, W) float32 (NaN unknown), ``flow``
    (n, H, W, 2) float32 (NaN unknown).
    """

    def __init__(self, folder: Path, n_frames: int, height: int, width: int) -> None:
        self.folder = Path(folder)
        self.n_frames, self.height, self.width = n_frames, height, width
        self.paths = {k: self.folder / f"{k}.npy" for k in ("images", "depth", "flow")}
        self._maps: dict[str, np.ndarray] = {}

    def __getattr__(self, name: str) -> np.ndarray:
        paths = self.__dict__.get("paths", {})
        if name not in paths:
            raise AttributeError(name)
        maps = self.__dict__["_maps"]
        if name not in maps:
            maps[name] = np.load(paths[name], mmap_mode="r")
        return maps[name]

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_maps"] = {}
        return state


def open_processed_sequence(
    seq_dir: str | Path, require: tuple[str, ...] = SPEC_FRAME_KINDS
) -> ProcessedSequence:
    """Open and validate one sequence folder ``<root>/seqN``.

    Args:
        seq_dir: the sequence folder.
        require: the per-frame folders that must be complete (default: all four of the spec).

    Raises:
        ProcessedFormatError: a file is missing or has the wrong shape; the message names it.
    """
    return ProcessedSequence(seq_dir, require=require)
