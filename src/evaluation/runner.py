"""``python -m src.eval``: checkpoints -> every test sequence -> tables, images, odometry check.

Writes into the run folder:

- ``results.md``: the paper's Table 2 layout (Input EPE, each method's EPE and Ratio per test
  sequence), image quality of the corrected images (PSNR / SSIM vs GS1) and frames/s of the
  networks, the projection and the image correction;
- ``results.csv`` (the table's numbers), ``metrics.json`` (``test/seqNN/...`` keys, see
  ``src.evaluation.metrics``, plus ``fps/...`` and ``quality/...``);
- ``corrected/seqNN/<method>/<i>.png``: the corrected GS images;
- with ``odometry.enabled``: ``odometry.json`` / ``odometry.md`` (monocular VO on RS, corrected
  and GS1 images of one test sequence, and on ``gs1_cv``, the RS images corrected with the
  constant-velocity flow ``flows_rs2gs_cv`` where the processed folder has it; ATE after Sim(3)
  alignment and per-pair rotation errors) and ``dso/seqNN/`` (the corrected sequence in DSO's
  layout).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import cv2
import hydra
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from src.correction.inverse_warp import correct_image
from src.data.processed import ProcessedSequence
from src.evaluation.metrics import SequenceScores, metric_dict, table_csv, table_markdown
from src.evaluation.pipeline import (
    REFERENCES,
    SequenceRun,
    StageTimer,
    corrected_path,
    evaluate_sequence,
)
from src.formats.processed import SENSOR_CHANNELS
from src.geometry import intrinsics_to_matrix
from src.models.checkpoints import LoadedModel, load_checkpoint_model
from src.odometry.dso_export import export_dso_sequence
from src.odometry.evaluate import gt_poses_from_table, vo_comparison
from src.utils.errors import UserError
from src.utils.io import save_json_atomic, save_text_atomic
from src.utils.tables import fmt, markdown_table

log = logging.getLogger(__name__)

__all__ = [
    "EvalError",
    "check_imu",
    "fps_metrics",
    "load_models",
    "method_labels",
    "open_test_sequences",
    "run_eval",
    "write_results",
]

REFERENCE_LABELS = {"gyro": "Gyro integration", "oracle": "Oracle poses"}


class EvalError(UserError):
    """The eval cannot run as configured; the message names the setting and what is wrong."""


def open_test_sequences(cfg: DictConfig) -> dict[int, ProcessedSequence]:
    """The test sequences of ``cfg.data`` (``cfg.seqs`` or the data's ``test_seqs``), validated.

    The datamodule's ``prepare_data`` runs first (the simulated data module records and
    processes its sequences when absent).
    """
    dm = hydra.utils.instantiate(cfg.data)
    dm.prepare_data()
    found = dm.open_sequences()
    wanted = [int(s) for s in (cfg.get("seqs") or dm.hparams.test_seqs)]
    missing = [s for s in wanted if s not in found]
    if missing:
        raise EvalError(
            f"test sequence(s) {missing} not in {dm.root} (it holds {sorted(found)}); "
            "set seqs=[...] or data.test_seqs=[...]"
        )
    seqs = {s: found[s] for s in wanted}
    sizes = {(q.width, q.height) for q in seqs.values()}
    if len(sizes) != 1:
        raise EvalError(f"test sequences have different image sizes: {sorted(sizes)}")
    return seqs


def load_models(
    cfg: DictConfig, size: tuple[int, int] | None, device: str
) -> tuple[dict[str, LoadedModel], LoadedModel | None]:
    """The pose models (``pose_ckpt`` as ``model``, then ``compare.<name>``) and the depth model
    (``depth_ckpt``, with ``depth=pred``; required there unless only the depth-free gyro
    reference runs), checked against the data's image ``size`` (W, H)."""
    if cfg.depth not in ("pred", "gt"):
        raise EvalError(f"depth must be pred or gt, got {cfg.depth!r}")
    pose_ckpt = cfg.get("pose_ckpt") or cfg.get("ckpt_path")
    sensors = cfg.get("sensors")
    pose: dict[str, LoadedModel] = {}
    if pose_ckpt:
        pose["model"] = load_checkpoint_model(pose_ckpt, "pose", "pose_ckpt", sensors, size, device)
    for name, path in (cfg.get("compare") or {}).items():
        if name in pose or name in REFERENCES:
            raise EvalError(f"compare.{name}: the name is taken (model, {', '.join(REFERENCES)})")
        pose[str(name)] = load_checkpoint_model(path, "pose", f"compare.{name}", None, size, device)
    depth = None
    needs_depth = bool(pose) or "oracle" in cfg.references
    if cfg.depth == "pred" and (needs_depth or cfg.get("depth_ckpt")):
        if not cfg.get("depth_ckpt"):
            raise EvalError(
                "depth=pred needs depth_ckpt=<RsDepthNet checkpoint>; or depth=gt to use the "
                "ground-truth depth (isolates the pose network)"
            )
        depth = load_checkpoint_model(cfg.depth_ckpt, "depth", "depth_ckpt", None, size, device)
    elif cfg.get("depth_ckpt"):
        log.info("depth=gt: depth_ckpt is not used")
    return pose, depth


def check_imu(pose: Mapping[str, LoadedModel], seqs: Iterable[ProcessedSequence]) -> None:
    """Every pose model's IMU channels must hold data in every sequence (finite, not all zero).

    Raises:
        EvalError: naming the sequence's IMU file, the model and the channels.
    """
    names = ("gx", "gy", "gz", "ax", "ay", "az")
    for seq in seqs:
        for key, m in pose.items():
            ch = list(SENSOR_CHANNELS[m.sensors])
            if not ch:
                continue
            imu = seq.row_imu[..., ch]
            bad = "non-finite values" if not np.isfinite(imu).all() else None
            if bad is None and not np.any(imu):
                bad = "only zeros"
            if bad:
                raise EvalError(
                    f"{seq.file('row_imu')}: {key} ({m.ckpt}) was trained with "
                    f"sensors={m.sensors!r} (channels {[names[c] for c in ch]}), but they hold "
                    f"{bad} in this data"
                )


def window_models(pose: Mapping[str, LoadedModel]) -> dict[str, dict[str, float]]:
    """The pose models that read the IMU around each frame (ImuWindowPoseNet) and their window
    (``past_s``, ``future_s``, ``rate_hz``, ``src.models.export.imu_window_of``)."""
    from src.models.export import imu_window_of

    return {k: w for k, m in pose.items() if (w := imu_window_of(m.net_args)) is not None}


def sequence_windows(
    cfg: DictConfig, pose: Mapping[str, LoadedModel], seqs: Mapping[int, ProcessedSequence]
) -> dict[int, dict[str, np.ndarray]]:
    """Per test sequence, the IMU window of every frame for each IMU-window pose model, cut from
    the raw recording the sequence was processed from (``raw_dir``, else
    ``data.imu_window.raw_dir``, else the simulated data module's raw folder), by the function
    training uses (``src.data.imu_window.imu_windows``)."""
    wanted = window_models(pose)
    if not wanted:
        return {s: {} for s in seqs}
    from src.data.imu_window import imu_windows

    raw = cfg.get("raw_dir") or OmegaConf.select(cfg, "data.imu_window.raw_dir", default=None)
    if not raw:
        raw = getattr(hydra.utils.instantiate(cfg.data), "default_raw_dir", None)
    if not raw:
        names = ", ".join(f"{k} ({pose[k].ckpt})" for k in wanted)
        raise EvalError(
            f"{names} read(s) the IMU around each frame, cut from the raw recordings the test "
            "sequences were processed from: give raw_dir=<folder of the dataset-seqN folders>"
        )
    out: dict[int, dict[str, np.ndarray]] = {s: {} for s in seqs}
    for name, window in wanted.items():
        for s, arr in imu_windows(seqs, raw, window).items():
            out[s][name] = arr
    return out


def method_labels(pose: Mapping[str, LoadedModel], depth: str) -> dict[str, str]:
    """Column header of every method (pose models by their network and IMU setting)."""
    labels = {}
    for name, m in pose.items():
        net = {"SMARSC": "SMARSC", "IMU window": "ImuWindowPoseNet"}.get(
            m.label, f"RsPoseNet ({m.label})"
        )
        labels[name] = net if name == "model" else f"{name}: {net}"
    labels.update(REFERENCE_LABELS)
    if depth == "gt":
        labels = {k: f"{v}, GT depth" for k, v in labels.items()}
    return labels


def fps_metrics(timer: StageTimer, pose: Mapping[str, LoadedModel]) -> dict[str, float]:
    """``fps/<stage>`` of every timed stage and ``fps/<method>/pipeline`` (depth + pose network
    + projection) of every pose model."""
    fps = {f"fps/{k}": v for k, v in timer.fps().items()}
    for name in pose:
        stages = [f"{name}/pose_net", f"{name}/projection", "depth_net"]
        secs = [timer.seconds[s] / timer.frames[s] for s in stages if s in timer.seconds]
        if secs:
            fps[f"fps/{name}/pipeline"] = 1.0 / sum(secs)
    return fps


def write_results(
    out: Path,
    runs: list[SequenceRun],
    labels: Mapping[str, str],
    extra: Mapping[str, float],
    header: str,
) -> dict[str, float]:
    """Write ``results.md``, ``results.csv``; return the metrics (written by the caller)."""
    scores: list[SequenceScores] = [r.scores for r in runs]
    metrics = metric_dict(scores)
    for r in runs:
        key = f"quality/seq{r.scores.seq_id:02d}"
        for name, vals in r.quality.items():
            finite = vals[np.isfinite(vals)]
            metrics[f"{key}/{name}"] = float(finite.mean()) if finite.size else math.nan
    metrics.update(extra)
    md = [
        header,
        "",
        table_markdown(scores, labels),
        "EPE in pixels; Ratio = share of images whose EPE is below their input EPE.",
        "",
    ]
    first = next(iter(scores[0].epe)) if scores and scores[0].epe else None
    if first is not None:
        md += [
            f"Corrected images ({labels.get(first, first)}) vs GS1:",
            "",
        ]
        rows = []
        for r in runs:
            q = {k: metrics[f"quality/seq{r.scores.seq_id:02d}/{k}"] for k in r.quality}
            rows.append(
                [f"{r.scores.seq_id:02d}", fmt(q["psnr_input"], 2), fmt(q["psnr"], 2),
                 fmt(q["ssim_input"], 4), fmt(q["ssim"], 4)]
            )  # fmt: skip
        header = ["Seq.", "PSNR input (dB)", "PSNR corrected (dB)", "SSIM input", "SSIM corrected"]
        md += [markdown_table(header, rows)]
    fps = {k: v for k, v in extra.items() if k.startswith("fps/")}
    if fps:
        rows = [[k[4:], v] for k, v in sorted(fps.items())]
        md += [markdown_table(["stage", "frames/s"], rows, digits=2)]
    save_text_atomic(out / "results.md", "\n".join(md))
    save_text_atomic(out / "results.csv", table_csv(scores))
    return metrics


def _odometry(cfg: DictConfig, seq: ProcessedSequence, run: SequenceRun, out: Path) -> dict:
    """VO on RS / corrected / GS1 frames of ``seq`` and the DSO export of the corrected ones."""
    if not run.images:
        raise EvalError("odometry.enabled needs the corrected images: save_images=primary or all")
    method = run.images[0].parent.name
    folder = out / "corrected" / f"seq{seq.seq_id:02d}" / method
    n = seq.n_frames if cfg.odometry.frames is None else min(int(cfg.odometry.frames), seq.n_frames)
    idx = np.arange(0, n, int(cfg.odometry.stride))
    if len(idx) < 3:
        raise EvalError(f"odometry: {len(idx)} frames of seq{seq.seq_id:02d}, need >= 3")
    corrected = [cv2.imread(str(corrected_path(folder, i)), cv2.IMREAD_UNCHANGED) for i in idx]
    inputs = {
        "rs": [seq.image(int(i)) for i in idx],
        "corrected": corrected,
        "gs1": [seq.image_gs(int(i)) for i in idx],
    }
    if all(seq.frame_path("flows_rs2gs_cv", int(i)).is_file() for i in idx):
        # paper Table 1's "GS1 gt_cv": RS images corrected with the constant-velocity flow
        flows = torch.from_numpy(np.stack([seq.flow_cv(int(i)) for i in idx]))
        rs = torch.from_numpy(np.stack(inputs["rs"]))
        inputs["gs1_cv"] = list(correct_image(rs, flows.float()).numpy())
    gt = gt_poses_from_table(seq.pose_w_cam1[idx])
    stamps = seq.pose_w_cam1[idx, 0] / float(cfg.odometry.frame_rate)
    K = intrinsics_to_matrix(torch.from_numpy(seq.intrinsics)).numpy()
    res = vo_comparison(inputs, K, gt, stamps, use_gt_scale=bool(cfg.odometry.gt_scale))
    result = {"seq": seq.seq_id, "method": method, "frames": idx.tolist(), **res}
    save_json_atomic(out / "odometry.json", result)
    lines = [
        f"Monocular VO on seq{seq.seq_id:02d} ({len(idx)} frames; corrected = {method}):",
        "",
    ]
    header = ["input", "ATE RMSE (m)", "rot. err. mean (deg)", "rot. err. median (deg)", "pairs ok"]
    rows = [
        [name, fmt(r["ate_rmse"], 4), r["rot_err_mean_deg"], r["rot_err_median_deg"],
         f"{int(r['pairs_ok'])}/{int(r['n_pairs'])}"]
        for name, r in res.items()
    ]  # fmt: skip
    lines.append(markdown_table(header, rows))
    save_text_atomic(out / "odometry.md", "\n".join(lines))
    if cfg.odometry.dso_export:
        all_idx = np.arange(seq.n_frames)
        images = (cv2.imread(str(corrected_path(folder, i)), cv2.IMREAD_UNCHANGED) for i in all_idx)
        export_dso_sequence(
            out / "dso" / f"seq{seq.seq_id:02d}",
            images,
            seq.pose_w_cam1[:, 0] / float(cfg.odometry.frame_rate),
            seq.intrinsics,
            (seq.width, seq.height),
            relative=bool(cfg.odometry.get("dso_relative_intrinsics", False)),
        )
    return result


def run_eval(cfg: DictConfig) -> tuple[dict[str, float], dict[str, Any]]:
    """The eval task (see module docstring); returns ``(metrics, objects)``."""
    out = Path(cfg.paths.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    device = str(cfg.device)
    seqs = open_test_sequences(cfg)
    first = next(iter(seqs.values()))
    size = (first.width, first.height)
    pose, depth = load_models(cfg, size, device)
    check_imu(pose, seqs.values())
    windows = sequence_windows(cfg, pose, seqs)
    references = [str(r) for r in cfg.references]
    if cfg.depth == "gt" and "oracle" in references:
        log.info(
            "depth=gt: the oracle (ground-truth poses and depth) is the ground truth; left out"
        )
        references.remove("oracle")
    if not pose and not references:
        raise EvalError("nothing to evaluate: give pose_ckpt=... and/or references=[gyro, ...]")
    runs: list[SequenceRun] = []
    timer = StageTimer(torch.device(device))
    for s, seq in seqs.items():
        log.info(f"evaluating seq{s:02d} ({seq.n_frames} frames)")
        run = evaluate_sequence(
            seq,
            out,
            pose_models=pose,
            depth_model=depth,
            references=references,
            depth=str(cfg.depth),
            batch_size=int(cfg.batch_size),
            device=device,
            save_images=str(cfg.save_images),
            row_delay_s=cfg.get("row_delay_s"),
            cache_dir=cfg.data.get("cache_dir"),
            imu_windows=windows[s],
        )
        runs.append(run)
        timer.merge(run.timer)
    labels = method_labels(pose, str(cfg.depth))
    what = ", ".join(
        f"{k}={cfg.get(k)}" for k in ("pose_ckpt", "depth_ckpt", "depth") if cfg.get(k)
    )
    header = f"# RS correction on {cfg.data.root}\n\n{what or 'references only'}; device {device}"
    metrics = write_results(out, runs, labels, fps_metrics(timer, pose), header)
    objects: dict[str, Any] = {"cfg": cfg, "runs": runs, "pose": pose, "depth": depth}
    if cfg.odometry.enabled:
        s = int(cfg.odometry.seq) if cfg.odometry.seq is not None else next(iter(seqs))
        if s not in seqs:
            raise EvalError(f"odometry.seq={s} is not a test sequence ({sorted(seqs)})")
        odo = _odometry(cfg, seqs[s], runs[list(seqs).index(s)], out)
        for name in (k for k in ("rs", "corrected", "gs1", "gs1_cv") if k in odo):
            metrics[f"odometry/{name}/ate_rmse"] = odo[name]["ate_rmse"]
            metrics[f"odometry/{name}/rot_err_mean_deg"] = odo[name]["rot_err_mean_deg"]
        objects["odometry"] = odo
    log.info(f"results: {out / 'results.md'}")
    return metrics, objects
