"""``python -m src.bench target=shipped``: make the shipped networks and measure them
(conf/target/shipped.yaml; :mod:`src.models.shipped`).

1. **Train** each job of ``jobs`` (``python -m src.train experiment=shipped_depth|shipped_pose``
   on the simulated rigs of conf/data/sim_rigs.yaml) into ``work_dir/runs/<name>``; a job whose
   run folder already holds its ``metrics.json`` is not trained again (an interrupted bench
   resumes), and ``train=false`` only reuses them.
2. **Ship**: each run's ``checkpoints/best.ckpt`` rebuilt and written as a slim checkpoint
   (weights, hyper-parameters and model spec, no optimiser state:
   :func:`src.models.checkpoints.save_checkpoint`) into ``weights_dir`` with ``shipped.json``:
   per network its file, SHA-256, size, training command, seconds, commit, machine, training
   data and test metrics.
3. **Held-out rigs**: each ``held_out`` recording (``python -m src.simulate``: sizes, fields of
   view, lenses, readouts in both directions and IMU rates that no training rig has) corrected
   by ``python -m src.correct score=true`` with ``method=gyro``, ``method=network`` (no model
   option: the shipped weights) and ``method=network shipped=causal``; EPE against the
   simulator's truth.
4. **Speed**: a ``speed_size`` recording corrected without scoring by ``method=gyro`` and by
   ``method=network`` in this run, ``speed_repeats`` pairs back to back: frames/s end to end,
   each pair's ratio and the medians, the load average around every run, and the network's
   milliseconds per stage (where the time goes).
5. Writes ``out_md`` (+ ``.csv``) and the model card ``model_card``, goals met or missed, and
   each rig's network EPE against the results file it replaces (the same networks: a change
   of the serving path must leave it within float rounding).
"""

from __future__ import annotations

import csv
import json
import os
import re
import time
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from src.benchmarks.commands import provenance_lines, run_command, summary_of
from src.benchmarks.provenance import provenance
from src.utils.errors import UserError
from src.utils.io import file_sha256, save_json_atomic, save_text_atomic
from src.utils.tables import csv_table, fmt, markdown_table

__all__ = ["run"]

# job name -> the shipped network it becomes (src.models.shipped.SHIPPED)
_KINDS = {"depth": "depth", "pose": "pose", "pose_causal": "pose"}
_METHODS = {
    "gyro": ["method=gyro"],
    "network": ["method=network"],
    "network_causal": ["method=network", "shipped=causal"],
}


def _train(cfg: DictConfig, work: Path) -> dict[str, dict[str, Any]]:
    """Train (or reuse) every job; per job its run folder, command and seconds."""
    out = {}
    for name, args in cfg.jobs.items():
        if name not in _KINDS:
            raise UserError(f"target.jobs.{name}: the shipped networks are {list(_KINDS)}")
        run = work / "runs" / name
        args = [*map(str, args), f"seed={cfg.seed}", "logger=csv", f"hydra.run.dir={run}",
                *map(str, cfg.train_args)]  # fmt: skip
        line = "python -m src.train " + " ".join(args)
        done = (run / "metrics.json").is_file() and (run / "checkpoints" / "best.ckpt").is_file()
        seconds = None
        if not done:
            if not cfg.train:
                raise UserError(f"train=false: {run} holds no finished run of job {name}")
            t0 = time.perf_counter()
            run_command("src.train", args, work / "logs" / f"train_{name}.log", f"job {name}")
            seconds = time.perf_counter() - t0
            (run / "seconds.txt").write_text(f"{seconds:.1f}\n")
        elif (run / "seconds.txt").is_file():
            seconds = float((run / "seconds.txt").read_text())
        out[name] = {"run": run, "command": line, "seconds": seconds}
    return out


def _ship(cfg: DictConfig, trained: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Slim checkpoints and ``shipped.json`` in ``weights_dir``; returns the manifest."""
    from src.models.checkpoints import load_checkpoint_model, save_checkpoint
    from src.models.shipped import MANIFEST, SHIPPED

    weights = Path(cfg.weights_dir)
    prov = provenance()
    old = json.loads((weights / MANIFEST).read_text()) if (weights / MANIFEST).is_file() else {}
    manifest = {}
    for name, t in trained.items():
        run = t["run"]
        loaded = load_checkpoint_model(run / "checkpoints" / "best.ckpt", _KINDS[name], name)
        path = save_checkpoint(weights / SHIPPED[name][0], loaded.module, camera=None)
        run_cfg = OmegaConf.load(run / ".hydra" / "config.yaml")
        metrics = json.loads((run / "metrics.json").read_text())
        # the training run's own commit and machine (src.train writes run_info.json)
        info = json.loads((run / "run_info.json").read_text())
        commit = info["git_commit"] + (" (with uncommitted changes)" if info["git_dirty"] else "")
        sha = file_sha256(path)
        same = (old.get(name) or {}).get(
            "sha256"
        ) == sha  # the same weights: shipped when they were
        manifest[name] = {
            "file": path.name,
            "sha256": sha,
            "bytes": path.stat().st_size,
            "kind": _KINDS[name],
            "what": SHIPPED[name][2],
            "net": loaded.net_args,
            "trained_by": t["command"],
            "train_seconds": info.get("wall_s", t["seconds"]),
            "commit": commit,
            "machine": info["machine"],
            "shipped_at": old[name]["shipped_at"] if same else prov["commit"],
            "data": OmegaConf.to_container(run_cfg.data, resolve=True),
            "test_metrics": {
                k: v for k, v in metrics.items() if k.startswith("test/") and "/seq" not in k
            },
        }
    save_json_atomic(weights / MANIFEST, manifest)
    return manifest


def _score(summary: dict[str, Any]) -> dict[str, Any]:
    s = summary.get("score") or {}
    return {"epe_input": s.get("epe_input"),
            "epe": s.get("epe_corrected"), "frames": s.get("frames"),
            "psnr": s.get("psnr_corrected")}  # fmt: skip


def _held_out(cfg: DictConfig, work: Path) -> list[dict[str, Any]]:
    """Record and correct every held-out rig with each method; EPE per method."""
    rows = []
    names = list(cfg.held_out) if cfg.rigs is None else [str(n) for n in cfg.rigs]
    unknown = [n for n in names if n not in cfg.held_out]
    if unknown:
        raise UserError(f"target.rigs: {unknown} are not in target.held_out {list(cfg.held_out)}")
    for name in names:
        sim_args = cfg.held_out[name]
        raw = work / "held_out" / name
        args = [f"out_dir={raw}", "seqs=[1]", f"frames={cfg.frames}", "progress=false",
                *map(str, sim_args)]  # fmt: skip
        sim_line = run_command("src.simulate", args, work / "logs" / f"sim_{name}.log", name)
        rec = raw / "dataset-seq1"
        row = {"name": name, "simulate": sim_line, "sim_args": list(map(str, sim_args)),
               "scores": {}, "commands": {}}  # fmt: skip
        for method, margs in _METHODS.items():
            out = work / "corrected" / name / method
            cargs = [f"input={rec}", *margs, "score=true", f"out_dir={out}", "overwrite=true",
                     "progress=false"]  # fmt: skip
            row["commands"][method] = run_command(
                "src.correct", cargs, work / "logs" / f"correct_{name}_{method}.log", name
            )
            summary = summary_of(out)
            row["scores"][method] = _score(summary)
            if method == "network":
                row["camera"] = summary["camera"]
        rows.append(row)
    return rows


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _speed(cfg: DictConfig, work: Path) -> dict[str, Any]:
    """Frames/s end to end of method=gyro and method=network (shipped) at ``speed_size``:
    ``speed_repeats`` pairs, gyro then network, each pair's ratio measured back to back (on a
    shared machine the load moves between pairs); the medians, every pair, the load average
    around each run and the network's seconds per stage (``summary.json``) of its median run."""
    w, h = (int(x) for x in cfg.speed_size)
    raw = work / "speed"
    args = [f"out_dir={raw}", "seqs=[1]", f"frames={cfg.speed_frames}", "progress=false",
            f"raw_resolution=[{w},{h}]", "seed=107"]  # fmt: skip
    run_command("src.simulate", args, work / "logs" / "sim_speed.log", "speed")
    repeats = int(cfg.get("speed_repeats") or 1)
    if repeats < 1:
        raise UserError(f"target.speed_repeats: give at least 1, got {repeats}")
    runs: dict[str, list[dict[str, Any]]] = {"gyro": [], "network": []}
    for _ in range(repeats):
        for method in ("gyro", "network"):
            d = work / "speed_out" / method
            cargs = [f"input={raw / 'dataset-seq1'}", *_METHODS[method], f"out_dir={d}",
                     "overwrite=true", "progress=false", "check=off"]  # fmt: skip
            load0 = _load()
            line = run_command("src.correct", cargs, work / "logs" / f"speed_{method}.log",
                               "speed")  # fmt: skip
            s = summary_of(d)
            runs[method].append({
                "fps": s["fps"]["end_to_end"], "threads": s["threads"], "command": line,
                "frames": s["frames_written"], "seconds": s["seconds"],
                "load_avg": [load0, _load()],
            })  # fmt: skip
    ratios = [n["fps"] / g["fps"] for g, n in zip(runs["gyro"], runs["network"], strict=True)]
    out: dict[str, Any] = {"repeats": repeats, "pairs": runs, "ratios": ratios}
    for method, rs in runs.items():
        order = sorted(range(repeats), key=lambda i: rs[i]["fps"])
        out[method] = {
            **rs[order[(repeats - 1) // 2]],
            "fps": float(np.median([r["fps"] for r in rs])),
        }
    out["ratio"] = float(np.median(ratios))
    return out


def _previous(cfg: DictConfig) -> dict[str, Any] | None:
    """The results this run replaces (``out_md``'s ``.csv`` and the commit named in its
    header), to compare the EPE with; None when there are none."""
    out = Path(cfg.out_md)
    csv_path = out.with_suffix(".csv")
    if not csv_path.is_file():
        return None
    with csv_path.open(newline="") as f:
        rows = {r["rig"]: r for r in csv.DictReader(f)}
    commit = None
    if out.is_file():
        found = re.search(r"at commit `([0-9a-f]+)", out.read_text())
        commit = found.group(1) if found else None
    return {"rows": rows, "commit": commit, "file": str(csv_path)}


def _changes(rows: list[dict[str, Any]], previous: dict[str, Any] | None) -> list[str]:
    """Lines comparing each rig's network EPE (offline, causal) with the previous results'."""
    if not previous:
        return []
    lines, worst = [], 0.0
    for r in rows:
        old = previous["rows"].get(r["name"])
        if old is None:
            continue
        cells = []
        for method, col in (("network", "epe_network"), ("network_causal", "epe_network_causal")):
            new, was = r["scores"][method]["epe"], old.get(col)
            if new is None or not was:
                continue
            change = new / float(was) - 1.0
            worst = max(worst, abs(change))
            cells.append(f"{method} {float(was):.4f} -> {new:.4f} px ({100 * change:+.2f} %)")
        if cells:
            lines.append(f"- {r['name']}: " + "; ".join(cells))
    if not lines:
        return []
    return [
        f"EPE against the results this run replaced (`{previous['file']}`, commit "
        f"`{previous['commit'] or 'unknown'}`): largest change {100 * worst:.2f} %.",
        "",
        *lines,
        "",
    ]


def _speed_lines(cfg: DictConfig, speed: dict[str, Any]) -> list[str]:
    """The speed section: every pair with its load average, and the network's stages."""
    w, h = cfg.speed_size
    lines = [
        f"`python -m src.correct` on a {speed['network']['frames']}-frame {w} x {h} recording "
        "(the TUM rig), no scoring, frames/s end to end (from the first frame read to the last "
        f"PNG written); {speed['repeats']} pair(s) of runs, `method=gyro` then `method=network`, "
        "the ratio of each pair measured back to back. The machine is shared: the load average "
        "(1, 5, 15 min) is recorded before and after each run, and absolute frames/s under load "
        "are lower than on an idle machine; compare the ratios.",
        "",
        "| pair | gyro frames/s | network frames/s | network x gyro | load average (gyro start, "
        "network end) |",
        "|---|---|---|---|---|",
    ]
    for i, (g, n) in enumerate(zip(speed["pairs"]["gyro"], speed["pairs"]["network"],
                                   strict=True)):  # fmt: skip
        lines.append(f"| {i + 1} | {g['fps']:.1f} | {n['fps']:.1f} | {speed['ratios'][i]:.3f} | "
                     f"{g['load_avg'][0]}, {n['load_avg'][1]} |")  # fmt: skip
    lines += [
        f"| median | {speed['gyro']['fps']:.1f} | {speed['network']['fps']:.1f} | "
        f"{speed['ratio']:.3f} | |",
        "",
    ]
    sec = speed["network"]["seconds"]
    frames = speed["network"]["frames"]
    stages = [k for k in ("read", "undistort", "imu", "depth_net", "pose_net", "projection",
                          "correction", "write") if k in sec]  # fmt: skip
    lines += [
        f"Where the time goes (`method=network`, its median run, {speed['network']['threads']} "
        "torch thread(s); `summary.json` `seconds`, ms per frame; reading + undistorting run in "
        "a reader thread and the PNG writing in two writer threads beside the networks, "
        "projection and correction of the main thread):",
        "",
        "| " + " | ".join(stages) + " | end to end |",
        "|" + "---|" * (len(stages) + 1),
        "| "
        + " | ".join(f"{1e3 * sec[k] / frames:.2f}" for k in stages)
        + f" | {1e3 * sec['end_to_end'] / frames:.2f} |",
        "",
    ]
    return lines


def _ratio(row: dict[str, Any], method: str) -> float | None:
    a, b = row["scores"][method]["epe"], row["scores"]["gyro"]["epe"]
    return a / b if a is not None and b else None


def _write(cfg, manifest, rows, speed, previous=None, load=None) -> dict[str, Any]:
    g = cfg.goals
    header = ["rig", "simulator options", "output camera", "EPE input", "gyro", "network (offline)",
              "x gyro", "network (causal)", "x gyro"]  # fmt: skip
    table, csv_rows = [], []
    for r in rows:
        cam = r["camera"]
        s = r["scores"]
        ro, rc = _ratio(r, "network"), _ratio(r, "network_causal")
        cells = [r["name"], " ".join(r["sim_args"]),
                 f"{cam['size'][0]}x{cam['size'][1]} fx {cam['intrinsics'][0]:.1f}",
                 s["gyro"]["epe_input"], s["gyro"]["epe"], s["network"]["epe"], ro,
                 s["network_causal"]["epe"], rc]  # fmt: skip
        table.append([fmt(c) if isinstance(c, float) else c for c in cells])
        csv_rows.append(cells)
    ok_off = all((_ratio(r, "network") or 99) <= g.offline_ratio for r in rows)
    ok_causal = all((_ratio(r, "network_causal") or 99) <= g.causal_ratio for r in rows)
    ok_fps = speed["network"]["fps"] >= g.fps
    worst_off = max((_ratio(r, "network") or 99) for r in rows)
    worst_causal = max((_ratio(r, "network_causal") or 99) for r in rows)
    verdict = {True: "met", False: "missed"}
    goals = [
        f"- Offline (`method=network`, the shipped weights): EPE <= {g.offline_ratio}x "
        f"`method=gyro`'s on every held-out recording: worst {worst_off:.3f}x: "
        f"**{verdict[ok_off]}**",
        f"- Causal (`shipped=causal`): <= {g.causal_ratio}x: worst {worst_causal:.3f}x: "
        f"**{verdict[ok_causal]}**",
        f"- Speed at {cfg.speed_size[0]} x {cfg.speed_size[1]}: `method=network` "
        f"{speed['network']['fps']:.1f} frames/s end to end ({speed['network']['threads']} "
        f"threads), `method=gyro` {speed['gyro']['fps']:.1f} ({speed['gyro']['threads']} "
        f"threads): {speed['ratio']:.2f}x gyro's (median of {speed['repeats']} pair(s)); goal "
        f">= {g.fps} frames/s: **{verdict[ok_fps]}** (load average {speed['gyro']['load_avg'][0]}"
        " at the speed runs' start: the machine was "
        + ("shared, frames/s under load" if speed["gyro"]["load_avg"][0][0] >= 0.5 else "idle")
        + ")",
    ]
    lines = ["# The shipped networks on held-out rigs", "", *provenance_lines()]
    if load:
        lines += [f"Load average (1, 5, 15 min): {load[0]} at the start, {load[1]} at the end.", ""]
    lines += [
        "The shipped networks (`src/models/weights/`, docs/model-card.md) correct simulated "
        "recordings of rigs that no training rig has (conf/target/shipped.yaml `held_out`): "
        "`python -m src.correct input=<recording> method=network score=true` with no model "
        "option, against `method=gyro` on the same recording and frames' truth. EPE in px at "
        "the output camera (the recording's own, undistorted: `output camera`); "
        "`x gyro`: over `method=gyro`'s EPE.",
        "",
        markdown_table(header, table),
        *_changes(rows, previous),
        "## Goals",
        "",
        *goals,
        "",
        "## Speed",
        "",
        *_speed_lines(cfg, speed),
        "## Commands",
        "",
    ]
    for r in rows:
        lines.append(f"- {r['name']}: `{r['simulate']}`")
        for m, c in r["commands"].items():
            lines.append(f"  - {m}: `{c}`")
    lines += [f"- speed, {m}: `{speed[m]['command']}`" for m in ("gyro", "network")]
    out = Path(cfg.out_md)
    save_text_atomic(out, "\n".join(lines) + "\n")
    save_text_atomic(out.with_suffix(".csv"), csv_table(
        ["rig", "simulator options", "output camera", "epe_input", "epe_gyro", "epe_network",
         "ratio_network", "epe_network_causal", "ratio_network_causal"], csv_rows))  # fmt: skip
    _model_card(cfg, manifest, goals)
    return {"worst_offline_ratio": worst_off, "worst_causal_ratio": worst_causal,
            "fps_network": speed["network"]["fps"], "fps_gyro": speed["gyro"]["fps"]}  # fmt: skip


def _model_card(cfg: DictConfig, manifest: dict[str, Any], goals: list[str]) -> None:
    depth = manifest["depth"]
    rand = depth["data"].get("random") or {}
    total = sum(m["bytes"] for m in manifest.values())
    lines = ["# Model card: the shipped networks", "", *provenance_lines()]
    lines += [
        "Networks that `python -m src.correct method=network` uses when no checkpoint is "
        "given (src/models/shipped.py). They serve any camera: the output camera is the "
        "recording's own (undistorted), the depth network reads the focal length, the pose "
        "network each row's time.",
        "",
        "| name | file | what | size (bytes) | SHA-256 |",
        "|---|---|---|---|---|",
    ]
    for name, m in manifest.items():
        lines.append(f"| `shipped:{name}` | `src/models/weights/{m['file']}` | {m['what']} | "
                     f"{m['bytes']} | `{m['sha256'][:16]}...` |")  # fmt: skip
    lines += [
        "",
        f"All files: {total} bytes ({total / 2**20:.2f} MiB).",
        "",
        "## Training",
        "",
        f"Data: `conf/data/sim_rigs.yaml`: {rand.get('count')} simulated rigs drawn from seed "
        f"{rand.get('seed')}, {rand.get('seqs_per_rig')} sequences each of "
        f"{depth['data'].get('sim', {}).get('frames')} frames (sequences "
        f"{depth['data'].get('test_seqs')} test): processed sizes {rand.get('sizes')} "
        f"(recorded at {rand.get('raw_scale')}x), horizontal field of view "
        f"{rand.get('fov_deg')} deg (equidistant lens), readout {rand.get('readout_ms')} ms "
        f"top to bottom, IMU {rand.get('imu_rate_hz')} Hz with the BMI160 noise times "
        f"{rand.get('noise_scale')}, motion presets {rand.get('presets')}.",
        "",
    ]
    for name, m in manifest.items():
        sec = m["train_seconds"]
        metrics = ", ".join(f"{k} {v:.4g}" for k, v in sorted(m["test_metrics"].items()))
        lines += [
            f"- `shipped:{name}`: `{m['trained_by']}` at commit `{m['commit']}` "
            f"({'-' if sec is None else f'{sec / 60:.1f} min'} on {m['machine'].get('cpu')}, "
            f"{m['machine'].get('cores')} cores). Network: `{m['net'].get('_target_')}` "
            f"{ {k: v for k, v in m['net'].items() if k != '_target_'} }. Test (its run's "
            f"held-out sequences): {metrics}.",
        ]
    lines += [
        "",
        "## Held-out rigs",
        "",
        f"From `{cfg.out_md}` (docs/results/shipped.md), written in the same run:",
        "",
        *goals,
        "",
        "## Use and limits",
        "",
        "- Use: correcting rolling-shutter frames of a camera with a gyroscope and an "
        "accelerometer (the pose network dead-reckons it around each frame) and a calibration "
        "(intrinsics, lens, readout, T_cam_imu, camera-IMU offset), e.g. from "
        "`python -m src.calibrate`.",
        "- Trained on simulated rooms only (textured boxes and panels, docs/simulator.md). The "
        "depth network has never seen a real photograph: far from the simulator's scenes "
        "(outdoor, sky, people, depth beyond ~10 m) its depth, and so the translation part of "
        "the correction, is unreliable; the rotation part is the gyroscope's and holds. Check "
        "a real result with `quality=true` (docs/calibration.md) before trusting it.",
        "- The lever arm (the camera centre's offset from the IMU) is the translation of the "
        "recording's `T_cam_imu`: the window's specific force is moved to the camera centre "
        "with it. A calibration that states the axes only (a `recording.yaml` with "
        "`T_cam_imu: yxz`, a video's telemetry) has none, and the camera's velocity then "
        "misses `omega x r` (for a phone, a few cm times the rotation rate).",
        "- Not for: a recording without an accelerometer (refused), a camera without a "
        "gyroscope, stabilised video (refused by the readers), or any safety-relevant decision.",
        "- Reproduce: `python -m src.bench target=shipped` (trains, writes these files, "
        "measures). ONNX: `python -m src.export ckpt=shipped:pose size=[W,H] out=pose.onnx` "
        "and `ckpt=shipped:depth size=[w,h] out=depth.onnx` (an exported graph takes one "
        "image size: the pose network the output size `[W,H]` that `src.correct` then uses, the "
        "depth network its working size, e.g. `[256, 205]` for 640 x 512); then "
        "`src.correct method=network pose_ckpt=pose.onnx depth_ckpt=depth.onnx`.",
    ]
    save_text_atomic(Path(cfg.model_card), "\n".join(lines) + "\n")


def run(cfg: DictConfig) -> dict[str, Any]:
    """Train, ship, measure and write (module docstring); returns the headline numbers."""
    if not cfg.held_out:
        raise UserError("target.held_out: give at least one held-out rig")
    work = Path(cfg.work_dir)
    trained = _train(cfg, work)
    manifest = _ship(cfg, trained)
    load0 = _load()
    rows = _held_out(cfg, work)
    speed = _speed(cfg, work)
    return _write(cfg, manifest, rows, speed, _previous(cfg), (load0, _load()))
