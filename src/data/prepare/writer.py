"""Writer of the processed layout (``docs/formats.md``), atomic and resumable.

Every file is written with the project's atomic writer (:mod:`src.utils.io`: a temporary name in
its final folder, renamed into place), so an interrupted job never leaves a half-written file. A frame is finished when all its files
exist (``images_gs`` is written last); a rerun skips finished frames and redoes any other.

Layout written (``<out>/seq<NN>/cam1/``): the spec's files plus the extras

- ``flows_rs2gs_cv/<i>.npy``  float32 (H, W, 2) constant-velocity variant of the flow (gt_cv);
- ``prepare_meta.json``       the settings and raw-sequence identity the folder was made with (a
  rerun with other settings is refused instead of mixing two runs);
- ``prepare_summary.json``    the closing summary of the sequence (frames read, kept, dropped).
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from src.utils.errors import UserError
from src.utils.io import (
    remove_stray_temps,
    save_json_atomic,
    save_npy_atomic,
    save_png_atomic,
    save_text_atomic,
    temp_path,
)

__all__ = ["FRAME_FILES", "SequenceWriter", "seq_dir_name"]

# per-frame folders and the suffix of their files; images_gs is written last (completion marker)
FRAME_FILES: dict[str, str] = {
    "images": ".png",
    "depth": ".npy",
    "flows_rs2gs": ".npy",
    "flows_rs2gs_cv": ".npy",
    "images_gs": ".png",
}


def seq_dir_name(seq_id: int) -> str:
    """Folder name of a processed sequence: ``seq01``, ``seq02``, ... (``docs/formats.md``)."""
    return f"seq{int(seq_id):02d}"


class SequenceWriter:
    """Writes one processed sequence ``<out_dir>/seq<NN>/cam1``.

    Args:
        out_dir: root of the processed set.
        seq_id: sequence number N.
    """

    def __init__(self, out_dir: str | Path, seq_id: int) -> None:
        self.seq_dir = Path(out_dir) / seq_dir_name(seq_id)
        self.cam_dir = self.seq_dir / "cam1"

    def path(self, kind: str, i: int) -> Path:
        """Path of frame ``i``'s file of ``kind`` (a key of :data:`FRAME_FILES`)."""
        return self.cam_dir / kind / f"{i}{FRAME_FILES[kind]}"

    def prepare_folders(self) -> None:
        """Create the folders and delete temporary files an interrupted run left behind."""
        for kind in FRAME_FILES:
            (self.cam_dir / kind).mkdir(parents=True, exist_ok=True)
        for folder in [self.cam_dir, *(self.cam_dir / k for k in FRAME_FILES)]:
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
        path = self.cam_dir / "prepare_meta.json"
        meta = json.loads(json.dumps(meta, sort_keys=True, default=str))
        if path.is_file():
            old = json.loads(path.read_text())
            missing = [k for k in derived if k in meta and k not in old]
            if missing and old == {k: v for k, v in meta.items() if k not in missing}:
                save_json_atomic(path, meta, sort_keys=True)
                return True
            if old != meta:
                diff = sorted(k for k in set(old) | set(meta) if old.get(k) != meta.get(k))
                details = "; ".join(f"{k}: {old.get(k)!r} -> {meta.get(k)!r}" for k in diff)
                raise UserError(
                    f"{path}: this folder was prepared with other settings ({details}); "
                    "use another out_dir or delete the folder"
                )
            return True
        save_json_atomic(path, meta, sort_keys=True)
        return False

    def frame_done(self, i: int) -> bool:
        """True when every file of frame ``i`` exists."""
        return all(self.path(kind, i).is_file() for kind in FRAME_FILES)

    def _tmp(self, name: str) -> Path:
        return temp_path(self.cam_dir / name)

    def open_rows(self, name: str, n: int, height: int) -> np.memmap:
        """A ``(n, H, 6)`` float32 ``.npy`` array on disk under a temporary name, filled in chunks
        (so the row arrays of a long sequence never sit in memory); :meth:`commit_rows` renames it.
        """
        return np.lib.format.open_memmap(
            self._tmp(name), mode="w+", dtype=np.float32, shape=(n, height, 6)
        )

    def commit_rows(self, name: str, array: np.memmap) -> None:
        """Flush an array from :meth:`open_rows` and rename it to ``name`` (pose_cam1_v1.npy...)."""
        array.flush()
        del array
        os.replace(self._tmp(name), self.cam_dir / name)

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
        save_npy_atomic(self.cam_dir / "camera.npy", np.asarray(camera, dtype=np.float64))
        save_npy_atomic(self.cam_dir / "v1_lut.npy", np.asarray(lut, dtype=np.int64))
        buf = io.StringIO()
        for idx, row in zip(frame_index, T_world_cam1_row0_xyz_qxyzw, strict=True):
            buf.write(f"{int(idx)}," + ",".join(f"{x:.10f}" for x in row) + "\n")
        save_text_atomic(self.cam_dir / "pose_w_cam1.txt", buf.getvalue())

    def write_frame(
        self,
        i: int,
        image: np.ndarray,
        image_gs: np.ndarray,
        depth: np.ndarray,
        flow: np.ndarray,
        flow_cv: np.ndarray,
    ) -> None:
        """Write frame ``i``'s files (``images_gs`` last, marking the frame finished)."""
        save_png_atomic(self.path("images", i), image)
        save_npy_atomic(self.path("depth", i), depth.astype(np.float32))
        save_npy_atomic(self.path("flows_rs2gs", i), flow.astype(np.float32))
        save_npy_atomic(self.path("flows_rs2gs_cv", i), flow_cv.astype(np.float32))
        save_png_atomic(self.path("images_gs", i), image_gs)

    def write_summary(self, summary: dict[str, Any]) -> None:
        """Write ``prepare_summary.json``."""
        save_json_atomic(self.cam_dir / "prepare_summary.json", summary, sort_keys=True, default=str)
