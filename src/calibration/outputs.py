"""What ``python -m src.calibrate`` writes (``docs/calibration.md``, "Outputs"):

- ``calibration.json``: :meth:`src.calibration.estimate.Calibration.to_json` plus the input;
- ``camchain-imucam.yaml``: the recording's camera as a Kalibr block (``src.formats.kalibr``)
  with the estimated ``timeshift_cam_imu``, ``line_delay``, ``readout_direction`` and (when
  estimated) ``T_cam_imu`` in place of the stated ones; a refused value keeps the stated one;
- ``calibration.png``: the cost against the offset and against the signed row delay, the
  estimate and the stated values marked.

Each file is written under a temporary name and renamed (``src.utils.io``); they are written only
after the whole estimation succeeded.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from src.calibration.estimate import Calibration
from src.formats.kalibr import camchain_block, kalibr_camchain_text
from src.formats.recording import Recording, RsCamera
from src.utils.io import atomic_path, atomic_write, save_json_atomic

__all__ = ["calibrated_camera", "calibration_figure", "override_args", "write_outputs"]


def calibrated_camera(rec: Recording, cal: Calibration) -> RsCamera:
    """The recording's camera with the estimate in place of the stated timing and rotation."""
    cam = rec.camera
    out = replace(cam, timeshift_cam_imu_s=float(cal.timeshift_cam_imu_s))
    if cal.row_delay_s is not None:
        out = replace(
            out, row_delay_s=float(cal.row_delay_s), row_delay_source="src.calibrate estimate"
        )
    if cal.readout_direction is not None:
        out = replace(out, readout_direction=cal.readout_direction)
    if cal.rotation_estimated:
        T = np.eye(4) if cam.T_cam_imu is None else np.array(cam.T_cam_imu, dtype=np.float64)
        T[:3, :3] = cal.R_cam_imu
        out = replace(out, T_cam_imu=T)
    return out


def override_args(cal: Calibration) -> list[str]:
    """The ``src.correct`` overrides that apply the estimate to a layout without ``calib=``."""
    args = [f"timeshift_cam_imu={cal.timeshift_cam_imu_s:.9g}"]
    if cal.row_delay_s is not None:
        args.append(f"row_delay_s={cal.row_delay_s:.9g}")
    if cal.readout_direction is not None and cal.readout_direction != "top_to_bottom":
        args.append(f"readout_direction={cal.readout_direction}")
    if cal.rotation_estimated:  # the recording had no T_cam_imu (or one was searched again)
        rows = ",".join(f"[{','.join(f'{x:.9g}' for x in r)}]" for r in np.asarray(cal.R_cam_imu))
        args.append(f"T_cam_imu=[{rows}]")
    return args


def calibration_figure(cal: Calibration) -> Figure:
    """The figure of ``calibration.png``: the cost against the offset (left) and against the
    signed readout (right), each with the estimate +- its one sigma (the titles and legends say
    the numbers), a 2-sigma band and the stated value; the axes name their units."""
    fig = Figure(figsize=(11, 4.4), dpi=110)
    ax1, ax2 = fig.subplots(1, 2)
    u = cal.uncertainty
    model = cal.stats.get("model", "rotation")
    ylabel = f"mean {model} cost per point (Cauchy, px^2)"
    off = cal.curves["offset"]
    x = np.asarray(off["timeshift_s"]) * 1e3
    ax1.plot(x, off["cost"], color="C0", label="cost, other unknowns at the estimate")
    shift, sig = cal.timeshift_cam_imu_s * 1e3, u["timeshift_cam_imu_s"] * 1e3
    ax1.axvline(shift, color="C3", label=f"estimate {shift:+.3f} +- {sig:.3f} ms")
    ax1.axvspan(shift - 2 * sig, shift + 2 * sig, color="C3", alpha=0.15, label="+- 2 sigma")
    st = cal.stated.get("timeshift_cam_imu_s")
    if st is not None:
        ax1.axvline(st * 1e3, color="0.5", ls="--", label=f"stated {st * 1e3:+.3f} ms")
    ax1.set_xlabel("timeshift_cam_imu (ms; t_imu = t_cam + shift)")
    ax1.set_ylabel(ylabel)
    ax1.set_title(f"camera-IMU offset: {shift:+.3f} +- {sig:.3f} ms")
    ax1.legend(loc="best", fontsize=7)
    rows = cal.stats["rows"]
    if "row_delay" in cal.curves:
        ld = cal.curves["row_delay"]
        x = np.asarray(ld["signed_row_delay_s"]) * (rows - 1) * 1e3
        ax2.plot(x, ld["cost"], color="C0", label="cost, other unknowns at the estimate")
        title = "readout: refused"
        if cal.row_delay_s is not None:
            sign = 1.0 if cal.readout_direction != "bottom_to_top" else -1.0
            ro = sign * cal.row_delay_s * (rows - 1) * 1e3
            sro = u["row_delay_s"] * (rows - 1) * 1e3
            what = cal.readout_direction or "direction refused"
            ax2.axvline(ro, color="C3", label=f"estimate {abs(ro):.3f} +- {sro:.3f} ms ({what})")
            ax2.axvspan(ro - 2 * sro, ro + 2 * sro, color="C3", alpha=0.15, label="+- 2 sigma")
            title = f"readout: {abs(ro):.3f} +- {sro:.3f} ms, {what}"
        sld = cal.stated.get("row_delay_s")
        if sld is not None:
            sign = 1.0 if cal.stated.get("readout_direction") != "bottom_to_top" else -1.0
            ax2.axvline(sign * sld * (rows - 1) * 1e3, color="0.5", ls="--",
                        label=f"stated {sld * (rows - 1) * 1e3:.3f} ms")  # fmt: skip
        ax2.set_xlabel(f"readout = row delay x {rows - 1} rows (ms; < 0: bottom-to-top)")
        ax2.set_ylabel(ylabel)
        ax2.set_title(title)
        ax2.legend(loc="best", fontsize=7)
    else:
        ax2.set_axis_off()
        ax2.text(0.5, 0.5, "row delay not estimated", ha="center", va="center")
    fig.tight_layout()
    return fig


def write_outputs(rec: Recording, cal: Calibration, out_dir: str | Path, extra: dict[str, Any]
                  ) -> dict[str, str]:  # fmt: skip
    """Write the three files into ``out_dir`` (module docstring); returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    camera = calibrated_camera(rec, cal)
    # as Kalibr names them: cam0 (EuRoC: the camera folder, the block read back by camera=),
    # rostopic the bag's image topic, else the EuRoC / ROS convention /<name>/image_raw
    name = rec.camera_name if rec.format == "euroc" else "cam0"
    doc = {name: camchain_block(camera, rec.info.get("image_topic") or f"/{name}/image_raw")}
    paths = {
        "camchain": out / "camchain-imucam.yaml",
        "json": out / "calibration.json",
        "figure": out / "calibration.png",
    }
    atomic_write(paths["camchain"], kalibr_camchain_text(doc))
    body = {**extra, **cal.to_json(), "correct_overrides": override_args(cal)}
    save_json_atomic(paths["json"], _finite(body), indent=1, sort_keys=True)
    with atomic_path(paths["figure"]) as tmp:
        calibration_figure(cal).savefig(tmp, format="png")
    return {k: str(v) for k, v in paths.items()}


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, np.ndarray):
        return _finite(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
