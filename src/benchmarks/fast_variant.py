"""Benchmark ``target=fast_variant``: the fast network variant's accuracy in the simulated Table 2
setting, as trained, exported and quantised, beside the gyro-prior RsPoseNet.

Inputs: finished training runs (folders with ``checkpoints/best.ckpt`` and ``metrics.json``) of
``experiment=sim_table2_fast`` (FastRsPoseNet), ``sim_table2_fast_depth`` (FastDepthNet) and the
baseline ``sim_table2_gyro_prior`` (and any other Table 2 pose runs, ``other_runs``), one per
seed, on the processed Table 2 data (``data_root``, test sequences ``test_seqs``).

Measured here, on the test sequences, with the test of ``src.models.pose_module`` (the
ground-truth depth through the scan-line LUT, ``src.models.losses.predicted_flow``, EPE over the
pixels with known flow and depth, ``src.models.metrics.RsCorrectionMetrics``):

- every fast run's pose network in PyTorch (it reproduces the run's own ``metrics.json``), as
  exported ONNX with onnxruntime's graph optimisation (``fp32``), and with its convolutions
  quantised to int8 (``int8``, calibrated on ``calibration_frames`` training frames);
- the same with FastDepthNet's predicted depth instead of the truth (``+depth``: the whole fast
  method end to end, as ``python -m src.correct method=network`` runs it);
- the baselines' EPE from their runs' ``metrics.json`` (gyro-prior RsPoseNet; gyro integration on
  the same frames and pixels).

With ``speed=<bench.json of target=correct>`` the end-to-end frames/s of that benchmark are
quoted (with its load average). Writes ``fast_variant.md`` / ``fast_variant.json`` into ``out``
(the command, the git commit, the machine).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from src.benchmarks.provenance import provenance
from src.data.datamodules.processed import ProcessedDataModule
from src.formats.processed import POSE_SCALE
from src.inference.backends import Network, load_network
from src.inference.model_export import export_checkpoint
from src.models.export import optimize_onnx, quantize_onnx_int8
from src.models.losses import predicted_flow
from src.models.metrics import RsCorrectionMetrics
from src.utils.errors import UserError
from src.utils.io import atomic_write, save_json_atomic

__all__ = ["evaluate", "run"]


class FastVariantError(UserError):
    """A run folder given to ``target=fast_variant`` is not usable; the message names it."""


def _run_dir(path: str) -> Path:
    run = Path(path).expanduser()
    for need in ("checkpoints/best.ckpt", "metrics.json"):
        if not (run / need).is_file():
            raise FastVariantError(f"{run}: no {need} (a finished training run folder is needed)")
    return run


def _metrics(run: Path) -> dict[str, float]:
    return json.loads((run / "metrics.json").read_text())


def _loaders(cfg: DictConfig) -> tuple[Any, Any]:
    """The test loader and the validation loader (frames of the training sequences: the
    calibration frames of the int8 quantisation) of the processed Table 2 data."""
    dm = ProcessedDataModule(
        root=cfg.data_root, sensors="full", test_seqs=list(cfg.test_seqs),
        batch_size=int(cfg.batch_size), num_workers=0,
    )  # fmt: skip
    dm.prepare_data()
    dm.setup("fit")
    return dm.test_dataloader(), dm.val_dataloader()


def evaluate(
    pose: Network, loader, depth: Network | None = None, seqs: list[int] | None = None
) -> dict[str, Any]:
    """EPE of a pose network on a test loader (the pose module's test), with the ground-truth
    depth or, given ``depth``, that network's depth: ``{"epe", "epe_input", "images",
    "seqNN": {...}}``."""
    metrics = RsCorrectionMetrics(128)
    with torch.inference_mode():
        for batch in loader:
            row_delay_s = batch.get("row_delay_s")
            poses = pose(batch["image"], batch["imu"], row_delay_s) * POSE_SCALE
            if depth is None:
                d, mask = batch["depth"], batch["depth_mask"]
                flow_mask = batch["flow_mask"] & batch["depth_mask"]
            else:
                d = depth(batch["image"], intrinsics=batch["intrinsics"])
                mask = torch.ones_like(batch["depth_mask"])
                flow_mask = batch["flow_mask"]
            flow = predicted_flow(poses, d, mask, batch["intrinsics"], batch["lut"])
            metrics.update(flow, batch["flow"], flow_mask, batch["seq_id"])
    res = metrics.compute()
    out: dict[str, Any] = {k: float(res[k]) for k in ("epe", "epe_input")}
    out["images"] = int(res["images"])
    for g, r in sorted(res["groups"].items()):
        out[f"seq{int(g):02d}"] = {"epe": float(r["epe"]), "epe_input": float(r["epe_input"])}
    return out


def _feeds(loader, kind: str, count: int, sensors: str = "full") -> list[dict[str, np.ndarray]]:
    """Calibration inputs (frames of the training sequences) in an exported network's input
    layout."""
    from src.formats.processed import SENSOR_CHANNELS

    feeds: list[dict[str, np.ndarray]] = []
    for batch in loader:
        for i in range(len(batch["image"])):
            feed = {"image": batch["image"][i : i + 1].float().numpy()}
            if kind == "pose":
                ch = list(SENSOR_CHANNELS[sensors])
                feed["imu"] = batch["imu"][i : i + 1][..., ch].float().numpy()
                feed["row_delay_s"] = batch["row_delay_s"][i : i + 1].float().numpy()
            feeds.append(feed)
            if len(feeds) >= count:
                return feeds
    return feeds


def _exports(ckpt: Path, kind: str, work: Path, feeds: list[dict]) -> dict[str, Path]:
    """``fp32``: exported and graph-optimised; ``int8``: convolutions quantised, optimised."""
    plain = work / f"{kind}_plain.onnx"
    export_checkpoint(ckpt, "onnx", plain)
    files = {"fp32": work / f"{kind}_fp32.onnx", "int8": work / f"{kind}_int8.onnx"}
    optimize_onnx(plain, files["fp32"])
    quantize_onnx_int8(plain, work / f"{kind}_q.onnx", feeds)
    optimize_onnx(work / f"{kind}_q.onnx", files["int8"])
    return files


def _flops(size: tuple[int, int]) -> dict[str, Any]:
    """Floating-point operations (GFLOP, ``torch.utils.flop_counter``) of one image's forward
    pass at ``size`` (W, H): the fast variant's two networks and the paper's (ResNet-34
    RsPoseNet, RsDepthNet)."""
    from torch.utils.flop_counter import FlopCounterMode

    from src.models.components.backbone import weights_follow
    from src.models.components.fastnet import FastDepthNet, FastRsPoseNet
    from src.models.components.rsdepthnet import RsDepthNet
    from src.models.components.rsposenet import RsPoseNet

    w, h = size
    image, imu, dt = torch.rand(1, 1, h, w), torch.zeros(1, h, 6), torch.full((1,), 1e-4)
    with weights_follow():
        nets = {
            "FastRsPoseNet": (FastRsPoseNet(), (image, imu, dt)),
            "FastDepthNet": (FastDepthNet(), (image,)),
            "RsPoseNet (ResNet-34)": (RsPoseNet("resnet34", None, "full"), (image, imu)),
            "RsDepthNet": (RsDepthNet(), (image,)),
        }
    out: dict[str, Any] = {"size": f"{w}x{h}"}
    for name, (net, args) in nets.items():
        with torch.no_grad(), FlopCounterMode(display=False) as counter:
            net.eval()(*args)
        out[name] = counter.get_total_flops() / 1e9
    fast = out["FastRsPoseNet"] + out["FastDepthNet"]
    out["fast_share_of_paper"] = fast / (out["RsPoseNet (ResNet-34)"] + out["RsDepthNet"])
    return out


def _mean(xs: list[float]) -> float:
    return float(np.mean(xs)) if xs else float("nan")


def _speed(file: str) -> dict[str, Any]:
    """The network runs' frames/s of a ``target=correct`` results file (``speed=``), with its
    machine, load and whether the fast ONNX networks were int8."""
    bench = json.loads(Path(file).read_text())
    res = bench["results"]
    return {
        "file": file,
        "machine": bench.get("machine"),
        "fast_int8": res.get("fast_int8"),
        "load_avg": [res.get("load_avg_start"), res.get("load_avg_end")],
        "fps_total": {
            key: {"fps": res[key]["fps"]["total"], "threads": res[key]["threads"]}
            for key in res
            if key.split("_threads")[0] in ("onnx", "fast_onnx") and "fps" in res[key]
        },
    }


def _trained_with(runs: list[str]) -> dict[str, str]:
    """How each training run folder was trained (its ``.hydra/overrides.yaml`` as a
    ``python -m src.train`` command), for the runs that record it."""
    trained = {}
    for run_ in runs:
        over = Path(run_) / ".hydra" / "overrides.yaml"
        if run_ not in trained and over.is_file():
            import yaml

            args = [str(a) for a in yaml.safe_load(over.read_text()) or []]
            trained[run_] = "python -m src.train " + " ".join(args)
    return trained


def run(cfg: DictConfig) -> dict[str, Any]:
    """Measure and write the results (module docstring)."""
    if not cfg.get("fast_runs") or not cfg.get("gyro_prior_runs") or not cfg.get("depth_run"):
        raise FastVariantError(
            "give target.fast_runs=[<run>,...], target.gyro_prior_runs=[<run>,...] and "
            "target.depth_run=<run> (training run folders of experiment=sim_table2_fast, "
            "sim_table2_gyro_prior and sim_table2_fast_depth)"
        )
    torch.set_num_threads(int(cfg.threads))
    seqs = [int(s) for s in cfg.test_seqs]
    keys = [f"seq{s:02d}" for s in seqs]
    fast_runs = [_run_dir(r) for r in cfg.fast_runs]
    base_runs = {"Gyro prior RsPoseNet": [_run_dir(r) for r in cfg.gyro_prior_runs]}
    others = cfg.get("other_runs")
    others = OmegaConf.to_container(others, resolve=True) if OmegaConf.is_config(others) else {}
    for label, runs in (others or {}).items():
        base_runs[str(label)] = [_run_dir(r) for r in runs]
    depth_run = _run_dir(cfg.depth_run)
    test, calib = _loaders(cfg)
    load0 = [round(x, 2) for x in os.getloadavg()]
    rows: list[dict[str, Any]] = []

    def add(method: str, run: Path, variant: str, res: dict[str, Any]) -> None:
        row = {"method": method, "variant": variant, "run": str(run), "epe": res["epe"]}
        row.update({k: res[k]["epe"] for k in keys})
        row["epe_input"] = res["epe_input"]
        rows.append(row)

    for label, runs in base_runs.items():
        for run_ in runs:
            m = _metrics(run_)
            res = {"epe": m["test/epe"], "epe_input": m["test/epe_input"]}
            res.update({k: {"epe": m[f"test/{k}/epe"]} for k in keys})
            add(label, run_, "PyTorch (run's test)", res)
            g = {"epe": m["test/gyro_integration/epe"], "epe_input": m["test/epe_input"]}
            g.update({k: {"epe": m[f"test/{k}/gyro_integration/epe"]} for k in keys})
            add("Gyro integration", run_, "no learning (same frames)", g)
    with tempfile.TemporaryDirectory(prefix="fast_variant_") as tmp:
        work = Path(tmp)
        (work / "depth").mkdir()
        dfeeds = _feeds(calib, "depth", int(cfg.calibration_frames))
        dckpt = depth_run / "checkpoints" / "best.ckpt"
        dfiles = _exports(dckpt, "depth", work / "depth", dfeeds)
        depths = {"PyTorch": load_network(dckpt, "depth", "depth_run")}
        for variant, f in dfiles.items():
            depths[variant] = load_network(f, "depth", "depth_run", threads=int(cfg.threads))
        pfeeds = _feeds(calib, "pose", int(cfg.calibration_frames))
        for n, run_ in enumerate(fast_runs):
            ckpt = run_ / "checkpoints" / "best.ckpt"
            (work / f"pose{n}").mkdir()
            files = _exports(ckpt, "pose", work / f"pose{n}", pfeeds)
            nets = {"PyTorch": load_network(ckpt, "pose", "fast_runs")}
            for variant, f in files.items():
                nets[variant] = load_network(f, "pose", "fast_runs", threads=int(cfg.threads))
            for variant, net in nets.items():
                add("Fast (ours)", run_, variant, evaluate(net, test))
                if variant == "PyTorch":  # the run's own test, for comparison
                    rows[-1]["run_metrics_epe"] = _metrics(run_)["test/epe"]
                add("Fast (ours) + FastDepthNet", run_, variant,
                    evaluate(net, test, depth=depths[variant]))  # fmt: skip
    from src.models.checkpoints import load_checkpoint_model

    params = {}
    for label, ckpt, kind in (
        ("FastRsPoseNet", fast_runs[0] / "checkpoints" / "best.ckpt", "pose"),
        ("FastDepthNet", dckpt, "depth"),
        ("gyro-prior RsPoseNet", base_runs["Gyro prior RsPoseNet"][0] / "checkpoints/best.ckpt",
         "pose"),
    ):  # fmt: skip
        net = load_checkpoint_model(ckpt, kind, "runs").net
        params[label] = int(sum(p.numel() for p in net.parameters()))
    flops = _flops(tuple(int(x) for x in cfg.flops_size))
    goal = float(cfg.goal_ratio)
    summary: dict[str, Any] = {}
    for variant in ("PyTorch", "fp32", "int8"):
        fast = [r for r in rows if r["method"] == "Fast (ours)" and r["variant"] == variant]
        base = [r for r in rows if r["method"] == "Gyro prior RsPoseNet"]
        per = {k: _mean([r[k] for r in fast]) / _mean([r[k] for r in base]) for k in keys}
        summary[variant] = {
            "ratio_to_gyro_prior": per,
            "within_goal": all(v <= 1.0 + goal for v in per.values()),
        }
    speed = _speed(str(cfg.speed)) if cfg.get("speed") else None
    made = provenance()
    command = made["command"]
    trained = _trained_with([*(r["run"] for r in rows), str(depth_run)])
    report = {
        "command": command,
        "commit": made["commit"],
        "machine": made["machine"],
        "load_avg": {"start": load0, "end": [round(x, 2) for x in os.getloadavg()]},
        "test_seqs": seqs,
        "rows": rows,
        "summary": summary,
        "goal": f"EPE within {100 * goal:.0f} % of the gyro-prior RsPoseNet's on every test "
        "sequence (means over the seeds)",
        "speed": speed,
        "parameters": params,
        "gflops": flops,
        "trained_with": trained,
    }
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    save_json_atomic(out / "fast_variant.json", report, indent=1)
    atomic_write(out / "fast_variant.md", _markdown(report, keys))
    return {"summary": summary, "rows": len(rows), "out": str(out)}


def _markdown(report: dict[str, Any], keys: list[str]) -> str:
    rows = report["rows"]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["method"], r["variant"]), []).append(r)
    head = " | ".join(f"EPE {k}" for k in keys)
    lines = [
        "# The fast network variant in the simulated Table 2 setting",
        "",
        f"Written by `{report['command']}` (commit {report['commit']}) on "
        f"{report['machine'].get('cpu')} ({report['machine'].get('cores')} cores), load average "
        f"{report['load_avg']['start']} -> {report['load_avg']['end']}.",
        "",
        "Setting: `conf/experiment/sim_table2_*.yaml`, `conf/data/sim_table2.yaml` (handheld "
        "motion, 160 x 128, test sequences " + ", ".join(k[3:] for k in keys) + "). EPE in px, "
        "mean over the seeds (runs listed in `fast_variant.json`); the ground-truth depth as in "
        "the pose networks' test unless `+ FastDepthNet` (the fast method end to end). "
        "`fp32`: exported to ONNX with onnxruntime's graph optimisation; `int8`: its "
        "convolutions quantised to int8 (static, calibrated on training frames).",
        "",
        f"| method | variant | runs | {head} | EPE all | input EPE |",
        "|---|---|---|" + "---|" * (len(keys) + 2),
    ]
    for (method, variant), rs in groups.items():
        vals = " | ".join(f"{_mean([r[k] for r in rs]):.4f}" for k in keys)
        lines.append(
            f"| {method} | {variant} | {len(rs)} | {vals} | {_mean([r['epe'] for r in rs]):.4f} "
            f"| {_mean([r['epe_input'] for r in rs]):.3f} |"
        )
    lines += ["", f"Goal: {report['goal']}.", ""]
    mean = {
        m: {k: _mean([r[k] for r in rows if r["method"] == m and r["variant"] == v]) for k in keys}
        for m, v in (("Fast (ours)", "PyTorch"), ("Gyro integration", "no learning (same frames)"))
    }
    better = [k for k in keys if mean["Fast (ours)"][k] < mean["Gyro integration"][k]]
    worse = [k for k in keys if k not in better]
    lines.append(
        "- Against gyro integration on the same frames (no learning): the fast variant is "
        f"better on {', '.join(better) or 'no sequence'}, worse on {', '.join(worse) or 'none'}."
    )
    for variant, s in report["summary"].items():
        ratios = ", ".join(
            f"{k} {100 * (v - 1):+.1f} %" for k, v in s["ratio_to_gyro_prior"].items()
        )
        lines.append(
            f"- Fast (ours), {variant}: {ratios} against the gyro-prior RsPoseNet: "
            f"{'met' if s['within_goal'] else 'MISSED'}."
        )
    lines.append(
        "- Parameters: "
        + ", ".join(f"{k} {v / 1e6:.2f} M" for k, v in report["parameters"].items())
        + "."
    )
    fl = report["gflops"]
    lines.append(
        f"- Operations per image at {fl['size']} (GFLOP, torch.utils.flop_counter): "
        + ", ".join(
            f"{k} {v:.3f}" for k, v in fl.items() if k not in ("size", "fast_share_of_paper")
        )
        + f"; the fast variant needs {100 * fl['fast_share_of_paper']:.1f} % of the paper's."
    )
    if report.get("trained_with"):
        lines += ["", "The runs, trained with:", ""]
        lines += [f"- `{cmd}`" for cmd in report["trained_with"].values()]
    sp = report.get("speed")
    if sp:
        runs = ", ".join(
            f"{'the fast variant' if k.startswith('fast') else 'the paper networks'} "
            f"{v['fps']:.1f} frames/s ({v['threads']} thread{'s' * (v['threads'] > 1)})"
            for k, v in sp["fps_total"].items()
        )
        lines += [
            "",
            f"Speed at 320 x 256 end to end in ONNX (fast variant"
            f"{' int8' if sp['fast_int8'] else ''}), from `{sp['file']}` (load average "
            f"{sp['load_avg'][0]} -> {sp['load_avg'][1]}): {runs}.",
        ]
    return "\n".join(lines) + "\n"
