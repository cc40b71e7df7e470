"""The cue-rich simulated setting: corridor scene and pan motion (docs/results/image_only.md).

The default room scene's recordings stay what they were (the new setting is recorded only when
set); the corridor has floor-to-ceiling pillars clear of the camera path; the pan motion is a
dominant yaw about the camera's vertical axis."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from src.sim import SimConfig, record_dataset
from src.sim.record import _content_settings, plan_sequence
from src.sim.trajectory import PRESETS


def _plan(tmp_path: Path, seq: int = 1, **kw):
    cfg = SimConfig.from_mapping({"out_dir": str(tmp_path), "frames": 10,
                                  "raw_resolution": (160, 128), **kw})  # fmt: skip
    return cfg, plan_sequence(cfg, seq)


def test_the_room_scene_settings_are_not_recorded():
    assert "scene" not in _content_settings(SimConfig())  # recordings made before stay the same
    assert _content_settings(SimConfig(scene="corridor"))["scene"] == "corridor"


@pytest.mark.parametrize("seq", [1, 2, 3])
def test_corridor_pillars_span_floor_to_ceiling_and_keep_clear_of_the_camera(tmp_path, seq):
    cfg, plan = _plan(tmp_path, seq, scene="corridor", preset="pan")
    room, *objects = plan.truth.scene.boxes
    assert room.half[0] > 4 * room.half[1]  # long along x
    pillars = [b for b in objects if b.kind == "box"]
    doors = [b for b in objects if b.kind == "panel"]
    assert len(pillars) >= 8 and doors
    for b in pillars:  # floor to ceiling: the long vertical edges
        assert b.center[2] - b.half[2] == pytest.approx(0.0, abs=2e-3)
        assert b.center[2] + b.half[2] == pytest.approx(2 * room.half[2], abs=2e-3)
    # the camera path (every frame's first and last row) stays clear of every object
    traj = plan.truth
    t = np.concatenate([traj.row_times(ns)[[0, -1]] for ns in traj.frame_ns])
    cams = traj.T_world_cam("cam1", t)[:, :3, 3]
    for b in objects:
        d = np.maximum(np.abs(cams[:, :2] - b.center[:2]) - b.half[:2], 0.0)
        assert np.linalg.norm(d, axis=1).min() > cfg.min_depth_m


def test_pan_motion_is_a_dominant_yaw_of_the_camera(tmp_path):
    _, plan = _plan(tmp_path, 2, scene="corridor", preset="pan", frames=72)
    truth = plan.truth
    t = np.linspace(truth.frame_ns[0] * 1e-9, truth.frame_ns[-1] * 1e-9, 400)
    w_cam = truth.angular_velocity(t) @ truth.rig.cam1.T_cam_imu[:3, :3].T
    rms = np.sqrt((w_cam**2).mean(0))  # x right, y down (the vertical axis: yaw), z forward
    # (large yaw angles couple a little into the other body axes)
    assert rms[1] > 4 * rms[0] and rms[1] > 4 * rms[2] and rms[1] > 2.0
    assert (w_cam[:, 1] > 0.5).any() and (w_cam[:, 1] < -0.5).any()  # it pans both ways
    assert PRESETS["pan"].rot_axis_weights[0] > 5 * max(PRESETS["pan"].rot_axis_weights[1:])


def test_corridor_records_and_renders(tmp_path):
    record_dataset(tmp_path, seqs=(1,), frames=2, raw_resolution=(160, 128), progress=False,
                   scene="corridor", preset="pan")  # fmt: skip
    images = sorted((tmp_path / "dataset-seq1" / "dso" / "cam1" / "images").glob("*.png"))
    img = cv2.imread(str(images[0]), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (128, 160) and img.std() > 20  # textured walls, floor, pillars
    with pytest.raises(ValueError, match=r"scene must be one of \['room', 'corridor'\]"):
        record_dataset(tmp_path / "bad", seqs=(1,), frames=2, scene="hall", progress=False)
