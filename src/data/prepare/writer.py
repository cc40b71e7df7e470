"""Writer of the processed layout (``docs/formats.md``), atomic and resumable.

Every file is written with the project's atomic writer (:mod:`src.utils.io`: a temporary name in its
final folder, renamed into place), so an interrupted job never leaves a half-written file. A frame
is finished when all its files exist (``images_gs`` is written last); a rerun skips finished frames
and redoes any other.

Layout written (``<out>/seq<NN>/cam1/``, names and shapes from :mod:`src.formats.processed`): the
spec's files plus the extras

- ``flows_rs2gs_cv/<i>.npy``  float32 (H, W, 2) constant-velocity variant of the flow (gt_cv);
- ``prepare_meta.json``       the settings and raw-sequence identity the folder was made with (a
  rerun with other settings is refused instead of mixing two runs);
- ``prepare_summary.json``    the closing summary of the sequence (frames read, kept, dropped).

``src.prepare``, the WHU conversion and the synthetic sets (``src.data.datamodules.synthetic``)
all write through :class:`SequenceWriter`.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from src.formats.processed import (
    CAM_DIR,
    FRAME_FILES,
    META_FILE,
    SEQUENCE_FILES,
    SUMMARY_FILE,
    frame_file,
    seq_dir_name,
)
from src.utils.errors import UserError
from src.utils.io import (
    remove_stray_temps,
    save_json_atomic,
    save_npy_atomic,
    save_png_atomic,
    save_text_atomic,
    temp_path,
)

__all__ = ["SequenceWriter"]


class SequenceWriter:
    """Writes one processed sequence ``<out_dir>/seq<NN>/cam1``.

    Args:
        out_dir: root of the processed set.
        seq_id: sequence number N.
        kinds: the per-frame kinds written (keys of :data:`src.formats.processed.FRAME_FILES`;
            default all five; ``images_gs`` must be one, it marks a frame finished).
    """

    def __init__(
        self, out_dir: str | Path, seq_id: int, kinds: tuple[str, ...] = tuple(FRAME_FILES)
    ) -> None:
        unknown = sorted(set(kinds) - set(FRAME_FILES))
        if unknown or "images_gs" not in kinds:
            raise ValueError(
                f"kinds: {list(kinds)} must hold images_gs and be among {list(FRAME_FILES)}"
            )
        self.seq_dir = Path(out_dir) / seq_dir_name(seq_id)
        self.cam_dir = self.seq_dir / CAM_DIR
        self.kinds = tuple(kinds)

    def path(self, kind: str, i: int) -> Path:
        """Path of frame ``i``'s file of ``kind`` (a key of :data:`FRAME_FILES`)."""
        return self.cam_dir / frame_file(kind, i)

    def file(self, role: str) -> Path:
        """Path of a per-sequence file (a key of :data:`src.formats.processed.SEQUENCE_FILES`)."""
        return self.cam_dir / SEQUENCE_FILES[role].name

    def prepare_folders(self) -> None:
        """Create the folders and delete temporary files an interrupted run left behind."""
        for kind in self.kinds:
            (self.cam_dir / kind).mkdir(parents=True, exist_ok=True)
        for folder in [self.cam_dir, *(self.cam_dir / k for k in self.kinds)]:
            remove_stray_temps(folder, recursive=False)

    def check_meta(self, meta: dict[str, Any], derived: tuple[str, ...] = ("row_delay_s",)) -> bool:
        """Record the run's settings, or check them against an earlier run's.

        Args:
            meta: the settings (JSON-serialisable).
            derived: keys computed from the other settings (e.g. the processed ``row_delay_s``):
                an earlier run's file that lacks them but agrees on everything else is the same
                run recorded before those keys existed; it is completed in place.

        Returns:
            True when the folder already held a run with the same settings (resume).

        Raises:
            ValueError: naming the differing keys, when the folder was made with other settings.
        """
        path = self.cam_dir / META_FILE
        meta = json.loads(json.dumps(meta, sort_keys=True, default=str))
        if path.is_file():
            old = json.loads(path.read_text())
            missing = [k for k in derived if k in meta and k not in old]
            if missing and old == {k: v for k, v in meta.items() if k not in missing}:
                self.write_meta(meta)
                return True
            if old != meta:
                diff = sorted(k for k in set(old) | set(meta) if old.get(k) != meta.get(k))
                details = "; ".join(f"{k}: {old.get(k)!r} -> {meta.get(k)!r}" for k in diff)
                raise UserError(
                    f"{path}: this folder was prepared with other settings ({details}); "
                    "use another out_dir or delete the folder"
                )
            return True
        self.write_meta(meta)
        return False

    def write_meta(self, meta: dict[str, Any]) -> None:
        """Write ``prepare_meta.json`` as it is (:meth:`check_meta` checks an earlier run's)."""
        save_json_atomic(self.cam_dir / META_FILE, meta, sort_keys=True)

    def frame_done(self, i: int) -> bool:
        """True when every file of frame ``i`` exists."""
        return all(self.path(kind, i).is_file() for kind in self.kinds)

    def _tmp(self, role: str) -> Path:
        return temp_path(self.file(role))

    def open_rows(self, role: str, n: int, height: int) -> np.memmap:
        """A ``(n, H, 6)`` float32 ``.npy`` array of ``role`` (``row_poses`` or ``row_imu``) on
        disk under a temporary name, filled in chunks (so the row arrays of a long sequence never
        sit in memory); :meth:`commit_rows` renames it."""
        spec = SEQUENCE_FILES[role]
        return np.lib.format.open_memmap(
            self._tmp(role), mode="w+", dtype=spec.dtype, shape=(n, height, spec.shape[-1])
        )

    def commit_rows(self, role: str, array: np.memmap) -> None:
        """Flush an array from :meth:`open_rows` and rename it into place."""
        array.flush()
        del array
        os.replace(self._tmp(role), self.file(role))

    def write_rows(self, role: str, array: np.ndarray) -> None:
        """Write a whole ``(n, H, 6)`` row array (``row_poses`` or ``row_imu``) at once, in its
        float dtype (the small synthetic sets; :meth:`open_rows` fills a long sequence's)."""
        array = np.asarray(array)
        if array.ndim != 3 or array.shape[2] != 6 or array.dtype.kind != "f":
            raise ValueError(f"{role}: a float (n, H, 6) array, got {array.dtype} {array.shape}")
        save_npy_atomic(self.file(role), array)

    def write_sequence(
        self,
        camera: np.ndarray,
        lut: np.ndarray,
        frame_index: np.ndarray,
        T_world_cam1_row0_xyz_qxyzw: np.ndarray,
    ) -> None:
        """Write the per-sequence files other than the row arrays.

        Args:
            camera: ``(5,)`` fx, fy, cx, cy, tx.
            lut: ``(H, W)`` int scan-line LUT.
            frame_index: ``(n,)`` original (raw) frame index of each kept frame.
            T_world_cam1_row0_xyz_qxyzw: ``(n, 7)`` tx, ty, tz, qx, qy, qz, qw.
        """
        save_npy_atomic(self.file("camera"), np.asarray(camera, dtype=np.float64))
        save_npy_atomic(self.file("lut"), np.asarray(lut, dtype=np.int64))
        buf = io.StringIO()
        for idx, row in zip(frame_index, T_world_cam1_row0_xyz_qxyzw, strict=True):
            buf.write(f"{int(idx)}," + ",".join(f"{x:.10f}" for x in row) + "\n")
        save_text_atomic(self.file("pose_table"), buf.getvalue())

    def write_frame(
        self,
        i: int,
        image: np.ndarray,
        image_gs: np.ndarray,
        depth: np.ndarray,
        flow: np.ndarray,
        flow_cv: np.ndarray | None = None,
    ) -> None:
        """Write frame ``i``'s files (``images_gs`` last, marking the frame finished);
        ``flow_cv`` exactly when this writer's kinds hold ``flows_rs2gs_cv``."""
        if (flow_cv is None) == ("flows_rs2gs_cv" in self.kinds):
            raise ValueError(f"write_frame: flow_cv is needed exactly for kinds {self.kinds}")
        save_png_atomic(self.path("images", i), image)
        save_npy_atomic(self.path("depth", i), depth.astype(np.float32))
        save_npy_atomic(self.path("flows_rs2gs", i), flow.astype(np.float32))
        if flow_cv is not None:
            save_npy_atomic(self.path("flows_rs2gs_cv", i), flow_cv.astype(np.float32))
        save_png_atomic(self.path("images_gs", i), image_gs)

    def write_summary(self, summary: dict[str, Any]) -> None:
        """Write ``prepare_summary.json``."""
        save_json_atomic(self.cam_dir / SUMMARY_FILE, summary, sort_keys=True, default=str)
