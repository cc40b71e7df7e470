"""The shipped bench's speed and EPE-change sections (src/benchmarks/shipped.py), from made-up
run summaries: every pair, the medians, the stages in ms per frame, the change per rig."""

from __future__ import annotations

from omegaconf import OmegaConf

from src.benchmarks import shipped


def _pair(fps: float, load: float) -> dict:
    sec = {"read": 0.3, "depth_net": 0.6, "projection": 0.3, "end_to_end": 60 / fps}
    return {"fps": fps, "threads": 1, "command": "python -m src.correct ...", "frames": 60,
            "seconds": sec, "load_avg": [[load, 1.0, 1.0], [load, 1.0, 1.0]]}  # fmt: skip


def test_speed_lines_give_every_pair_the_medians_and_the_stages():
    gyro = [_pair(150.0, 0.1), _pair(100.0, 2.0), _pair(120.0, 1.0)]
    net = [_pair(50.0, 0.1), _pair(20.0, 2.0), _pair(40.0, 1.0)]
    ratios = [n["fps"] / g["fps"] for g, n in zip(gyro, net, strict=True)]
    speed = {"repeats": 3, "pairs": {"gyro": gyro, "network": net}, "ratios": ratios,
             "gyro": {**gyro[2], "fps": 120.0}, "network": {**net[2], "fps": 40.0},
             "ratio": sorted(ratios)[1]}  # fmt: skip
    cfg = OmegaConf.create({"speed_size": [640, 512]})
    text = "\n".join(shipped._speed_lines(cfg, speed))
    assert "| 2 | 100.0 | 20.0 | 0.200 | [2.0, 1.0, 1.0], [2.0, 1.0, 1.0] |" in text
    assert "| median | 120.0 | 40.0 | 0.333 | |" in text
    # ms per frame: 0.3 s / 60 frames = 5 ms; end to end 60 / 40 fps = 1.5 s -> 25 ms
    assert "| read | depth_net | projection | end to end |" in text
    assert "| 5.00 | 10.00 | 5.00 | 25.00 |" in text


def test_epe_changes_against_the_previous_results(tmp_path):
    md, csv = tmp_path / "shipped.md", tmp_path / "shipped.csv"
    cfg = OmegaConf.create({"out_md": str(md)})
    assert shipped._previous(cfg) is None  # nothing to compare with
    csv.write_text("rig,epe_network,epe_network_causal\nr1,0.2,0.4\nr2,0.1,\n")
    md.write_text("Written by `x` at commit `abc123` on vm.\n")
    prev = shipped._previous(cfg)
    assert prev["commit"] == "abc123"
    rows = [{"name": "r1", "scores": {"network": {"epe": 0.201}, "network_causal": {"epe": 0.4}}},
            {"name": "r2", "scores": {"network": {"epe": 0.1}, "network_causal": {"epe": 0.3}}},
            {"name": "new", "scores": {"network": {"epe": 1.0}}}]  # fmt: skip
    text = "\n".join(shipped._changes(rows, prev))
    assert "largest change 0.50 %" in text and "commit `abc123`" in text
    assert "- r1: network 0.2000 -> 0.2010 px (+0.50 %); network_causal 0.4000 -> 0.4000" in text
    assert "- r2: network 0.1000 -> 0.1000 px (+0.00 %)" in text and "new" not in text
