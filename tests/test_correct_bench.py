"""``python -m src.bench target=correct`` on a tiny recording (every run, every stage timed)."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest

from src.bench import run_benchmark
from src.benchmarks.correct import crop_rows, stream_frames, write_video_recording
from src.data.recording import open_recording
from src.sim import record_dataset
from tests.conftest import compose_config


# slow (34 s; pytest -m slow runs it)
@pytest.mark.slow
def test_correct_benchmark_runs_every_method(tmp_path):
    cfg = compose_config(
        "bench",
        [
            "target=correct",
            f"target.raw_dir={tmp_path / 'raw'}",
            "target.sim.frames=3",
            "target.sim.raw_resolution=[160,128]",
            "target.size=[64,64]",
            "target.backbone=resnet18",
            "target.threads=2",
            "target.gyro_threads=1",
            "target.batch_size=2",
            "target.warmup_frames=1",
            "target.alone_batch=2",
            "target.alone_batches=1",
            "target.calibration_frames=2",
            "target.gyro_sizes=[[160,128]]",
            "target.passes=2",
            "target.forward_frames=2",
            "target.file_runs=[mcap]",
            "target.startup_repeats=1",
            "+target.goals.gyro_160x128={total: 1.0e9, correction: 1.0}",
            f"target.results_dir={tmp_path / 'results'}",
        ],
        output_dir=tmp_path / "bench",
    )
    res = run_benchmark(cfg)["results"]
    assert res["size"] == "64x64" and res["frames"] == 3
    for alone in ("networks_alone", "fast_networks_alone"):
        a = res[alone]
        assert a["combined"] == pytest.approx(1 / (1 / a["depth_net"] + 1 / a["pose_net"]))
    for name in ("torch", "onnx", "fast_torch", "fast_onnx"):
        stages = ("read", "undistort", "imu", "depth_net", "pose_net", "correction", "write")
        assert res[name]["frames"] == 3
        assert res[name]["fps"]["total"] > 0 and all(res[name]["fps"][s] > 0 for s in stages)
        alone = res["fast_networks_alone" if name.startswith("fast") else "networks_alone"]
        assert res[name]["x_networks_alone"] == pytest.approx(
            res[name]["fps"]["total"] / alone["combined"]
        )
        assert res[name]["threads"] == 2 and len(res[name]["load_avg"]["start"]) == 3
    assert res["fast_int8"] is True
    for name in ("torch", "onnx", "fast_torch", "fast_onnx"):  # thread_variants: [1]
        assert res[f"{name}_threads1"]["threads"] == 1
        assert res[f"{name}_threads1"]["fps"]["total"] > 0
    assert res["networks_alone_threads1"]["combined"] > 0
    assert res["onnx_x_torch"] == pytest.approx(
        res["onnx"]["fps"]["total"] / res["torch"]["fps"]["total"]
    )
    g = res["gyro_160x128"]
    assert g["frames"] == 6 and g["png"]["frames"] == 3  # 3 frames, 2 passes
    for key in ("correction", "decode_encode", "total", "forward", "stage_projection"):
        assert g["fps"][key] > 0
    assert g["x_decode_encode"] == pytest.approx(g["fps"]["total"] / g["fps"]["decode_encode"])
    assert g["x_forward"] == pytest.approx(g["fps"]["correction"] / g["fps"]["forward"])
    assert all(g["png"]["fps"][s] > 0 for s in ("read", "imu", "projection", "correction", "write"))
    assert "depth_net" not in g["png"]["fps"]
    assert g["goals"]["total"]["met"] is False and g["goals"]["correction"]["met"] is True
    sc = g["src_correct"]  # the user's command, MP4 + .gcsv -> export=video, in its own process
    assert sc["frames"] == 3 and "export=video" in sc["command"] and sc["threads"] == 1
    sec = sc["seconds"]
    assert sc["fps"]["total"] == pytest.approx(3 / sec["end_to_end"])
    assert sec["end_to_end"] >= sec["wall"] and sec["encode_flush"] >= 0
    assert sc["fps"]["encode"] > 0 and sc["fps"]["read"] > 0 and sc["fps_wall"] < sc["fps"]["total"]
    nf = sc["no_frames"]  # frames=false: the MP4 alone
    assert nf["frames"] == 3 and "frames=false" in nf["command"] and nf["fps"]["total"] > 0
    assert sc["check"]["seconds"] > 0
    assert sc["check"]["share_of_40_frames"] == pytest.approx(
        sc["check"]["seconds"] / (40 * sec["end_to_end"] / 3)
    )
    st = res["startup"]  # src.correct's error line and --help against importing torch
    for key in ("input_error", "reader_error", "help"):
        assert st["x_import_torch"][key] == pytest.approx(
            st["seconds"][key] / st["seconds"]["import_torch"]
        )
    bag = res["bag_mcap"]  # the bag read / write stages of src.correct, export=rosbag
    assert bag["frames"] == 3 and "export=rosbag" in bag["command"]
    assert bag["fps"]["read"] > 0 and bag["fps"]["bag_write"] > 0 and bag["fps"]["total"] > 0
    md = (tmp_path / "results" / "realtime.md").read_text()
    assert "`method=gyro` 160x128: MP4 -> MP4 end to end" in md and "MISSED" in md
    assert "`method=gyro` 160x128: `src.correct` MP4 + .gcsv -> MP4 (export=video)" in md
    assert "`method=gyro` 160x128: `src.correct` mcap -> mcap (export=rosbag), end to end" in md
    assert "- `src.correct` mcap -> bag: " in md
    assert "`src.correct` MP4 + .gcsv -> MP4, frames=false (no PNG)" in md
    assert "- start-up: `src.correct` reports a missing input in " in md
    assert "fast variant, ONNX int8, 1 thread, end to end" in md and "python -m src.bench" in md
    assert (tmp_path / "results" / "realtime.json").is_file()


def _tiny_network_bench(tmp_path, *overrides: str):
    """The correct bench's config for network runs on a 3-frame 160 x 128 recording at 64 x 64,
    one thread, no thread variants, no start-up runs, plus ``overrides``."""
    return compose_config(
        "bench",
        ["target=correct", f"target.raw_dir={tmp_path / 'raw'}", "target.sim.frames=3",
         "target.sim.raw_resolution=[160,128]", "target.size=[64,64]", "target.threads=1",
         "target.batch_size=2", "target.warmup_frames=1", "target.alone_batch=2",
         "target.alone_batches=1", "target.thread_variants=[]", "target.startup=false",
         f"target.results_dir={tmp_path / 'results'}", *overrides],
        output_dir=tmp_path / "bench",
    )  # fmt: skip


def test_imu_window_runs_against_the_gyro_at_the_same_size(tmp_path):
    """target.runs=[imu_window, imu_window_fast, network_size_gyro]: the IMU-window model with
    each depth network through src.correct's call, and method=gyro through the same call."""
    cfg = _tiny_network_bench(
        tmp_path, "target.runs=[imu_window,imu_window_fast,network_size_gyro]"
    )
    res = run_benchmark(cfg)["results"]
    for name in ("imu_window", "imu_window_fast"):
        assert res[name]["frames"] == 3 and res[name]["fps"]["pose_net"] > 0
        alone = res[f"{name}_networks_alone"]
        assert res[name]["x_networks_alone"] == pytest.approx(
            res[name]["fps"]["total"] / alone["combined"]
        )
        assert res[f"{name}_x_network_size_gyro"] == pytest.approx(
            res[name]["fps"]["total"] / res["network_size_gyro"]["fps"]["total"]
        )
    assert res["network_size_gyro"]["frames"] == 3 and "depth_net" not in res["network_size_gyro"]
    md = (tmp_path / "results" / "realtime.md").read_text()
    assert "IMU-window model + FastDepthNet, PyTorch, 1 thread, end to end" in md
    assert "`method=gyro` 64x64 (the network runs' call)" in md
    assert "- `imu_window_x_network_size_gyro`: " in md


# slow (38 s under load 7; test_int8_onnx_of_the_paper_networks_is_scored is its fast part)
@pytest.mark.slow
def test_paper_networks_in_int8_run_and_are_scored_against_float(tmp_path):
    """target.runs=[onnx, onnx_int8]: the paper's networks exported, their convolutions
    quantised to int8 (calibrated on the recording), timed end to end, and their EPE against
    the simulator's truth beside the float ONNX networks' on the same frames; written to its own
    results file (results_name)."""
    cfg = _tiny_network_bench(
        tmp_path, "target.backbone=resnet18", "target.calibration_frames=2",
        "target.accuracy_frames=2", "target.runs=[onnx,onnx_int8]",
        "target.results_name=realtime_int8", "target.alone_repeats=2",
    )  # fmt: skip
    res = run_benchmark(cfg)["results"]
    assert res["onnx_int8"]["frames"] == 3 and res["onnx_int8"]["goal_fps"] == 10.0
    assert res["onnx_int8_x_onnx"] == pytest.approx(
        res["onnx_int8"]["fps"]["total"] / res["onnx"]["fps"]["total"]
    )
    acc = res["onnx_int8_accuracy"]
    assert acc["float"]["frames"] == acc["int8"]["frames"] == 2
    assert acc["epe_ratio"] == pytest.approx(acc["int8"]["epe"] / acc["float"]["epe"])
    assert 0 <= acc["flow_diff_px"]["mean"] <= acc["flow_diff_px"]["max"]
    assert acc["flow_diff_px"]["max"] > 0  # int8 is not the float network
    alone = res["onnx_int8_alone"]
    assert len(alone["pairs"]) == 2 and alone["ratio"] == pytest.approx(
        np.median([p["ratio"] for p in alone["pairs"]])
    )
    md = (tmp_path / "results" / "realtime_int8.md").read_text()
    assert "paper's networks, ONNX int8 (convolutions), 1 thread, end to end" in md
    assert "ONNX int8 against float ONNX on the recording's first 2 frames" in md
    assert "the EPE goal is not established by this run" in md
    assert "paper's networks alone in ONNX (1 threads, depth + pose" in md
    assert (tmp_path / "results" / "realtime_int8.json").is_file()
    assert not (tmp_path / "results" / "realtime.md").exists()


@pytest.fixture(scope="module")
def paper_int8(tmp_path_factory):
    """The paper's networks (ResNet-18 here, for time) at 64 x 64 on a tiny recording, exported
    as float ONNX and as int8 (:func:`src.benchmarks.correct.int8_onnx`)."""
    from src.benchmarks.correct import int8_onnx, random_checkpoints
    from src.data.undistort import build_undistortion
    from src.inference.model_export import export_checkpoint

    tmp = tmp_path_factory.mktemp("paper_int8")
    seq = record_dataset(tmp / "raw", seqs=(1,), frames=2, seed=1,
                         raw_resolution=[160, 128], fmt="euroc", progress=False)[0]  # fmt: skip
    rec = open_recording(seq)
    und = build_undistortion(rec.camera, (64, 64))
    ckpts = random_checkpoints(tmp, und.camera_spec(), "resnet18")
    files = {"float": {}, "int8": {}}
    for kind in ("pose", "depth"):
        files["float"][kind] = tmp / f"{kind}.onnx"
        export_checkpoint(ckpts[kind], "onnx", files["float"][kind])
        files["int8"][kind] = int8_onnx(ckpts[kind], kind, rec, (64, 64), 2, tmp, f"{kind}_q8")
    return rec, und, files, tmp


# slow (the fixture's export and quantisation: 43 s under load 8 on 2 cores)
@pytest.mark.slow
def test_int8_onnx_quantises_the_paper_networks_convolutions(paper_int8):
    """Calibrated on the recording's frames, the convolutions quantised (QDQ nodes around them);
    the pose file takes no row_delay_s (the paper's RsPoseNet has no gyro prior) and runs."""
    import onnx

    from src.inference.backends import load_network

    _, _, files, _ = paper_int8
    for kind in ("pose", "depth"):
        graph = onnx.load(str(files["int8"][kind])).graph
        assert {"QuantizeLinear", "DequantizeLinear"} <= {n.op_type for n in graph.node}
        assert "row_delay_s" not in {i.name for i in graph.input}
        net = load_network(files["int8"][kind], kind, "ckpt", threads=1)
        assert net.backend == "onnx" and net.camera["width"] == 64


# slow (56 s under load 7 with the fixture)
@pytest.mark.slow
def test_int8_accuracy_scores_both_variants_on_the_same_frames(paper_int8):
    from src.benchmarks.correct import int8_accuracy

    rec, und, files, tmp = paper_int8
    acc = int8_accuracy(rec, und, files, frames=2, batch=2, threads=1, work=tmp)
    assert acc["float"]["frames"] == acc["int8"]["frames"] == 2
    assert acc["epe_ratio"] == pytest.approx(acc["int8"]["epe"] / acc["float"]["epe"])
    assert 0 < acc["flow_diff_px"]["mean"] <= acc["flow_diff_px"]["max"]


def test_crop_rows_makes_a_recording_of_the_central_rows(tmp_path):
    seq = record_dataset(tmp_path / "raw", seqs=(1,), frames=2, seed=1, raw_resolution=[160, 128],
                         fmt="euroc", progress=False)[0]  # fmt: skip
    rec = open_recording(seq)
    crop = crop_rows(rec, 90, tmp_path / "crop")
    import cv2

    full = cv2.imread(str(rec.images[0]), 0)
    assert np.array_equal(cv2.imread(str(crop.images[0]), 0), full[19:109])
    assert crop.camera.resolution == (160, 90)
    assert crop.camera.intrinsics[3] == pytest.approx(rec.camera.intrinsics[3] - 19)
    assert crop.camera.intrinsics[2] == rec.camera.intrinsics[2]
    shift = crop.frame_ns - rec.frame_ns
    assert np.all(shift == round(19 * rec.camera.row_delay_s * 1e9))
    with pytest.raises(ValueError, match="2 <= height <= 128"):
        crop_rows(rec, 200, tmp_path / "bad")


def test_a_cropped_recording_written_as_video_and_gcsv_reads_back_the_same(tmp_path):
    seq = record_dataset(tmp_path / "raw", seqs=(1,), frames=3, seed=2, raw_resolution=[160, 128],
                         fmt="euroc", progress=False)[0]  # fmt: skip
    rec = crop_rows(open_recording(seq), 90, tmp_path / "crop")
    video = {"codec": "libx264", "preset": "ultrafast", "crf": 10, "threads": 0}
    log = write_video_recording(rec, tmp_path / "video", video)
    back = open_recording(log, lens=log.parent / "lens.json")
    assert back.format == "gcsv" and back.camera.resolution == (160, 90)
    lag = rec.frame_ns[0] % 1_000_000  # the crop moved the stamps off whole milliseconds
    assert lag == round(19 * rec.camera.row_delay_s * 1e9) % 1_000_000 and lag > 0
    np.testing.assert_array_equal(back.frame_ns, rec.frame_ns - lag)  # both clocks moved
    np.testing.assert_array_equal(back.imu.ns, rec.imu.ns - lag)  # the sim states no time shift
    np.testing.assert_allclose(back.camera.intrinsics, rec.camera.intrinsics, rtol=1e-12)
    assert back.camera.row_delay_s == pytest.approx(rec.camera.row_delay_s, rel=1e-9)
    w_back = back.imu.gyro @ back.camera.T_cam_imu[:3, :3].T  # the gyro in the camera
    np.testing.assert_allclose(w_back, rec.imu.gyro @ rec.camera.T_cam_imu[:3, :3].T, atol=1e-12)
    for i in range(len(rec)):
        err = back.read_frame(i).astype(np.float64) - rec.read_frame(i)
        assert 10 * np.log10(255.0**2 / np.mean(err**2)) > 35.0  # dB: crf 10
    back.close()
    with pytest.raises(ValueError, match="equidistant camera with T_cam_imu and an IMU"):
        write_video_recording(dataclasses.replace(rec, imu=None), tmp_path / "bad", video)


def test_stream_frames_keeps_order_bounds_memory_and_raises():
    seen: list[int] = []
    waiting: list[int] = []
    lock = threading.Lock()
    made = [0]

    def source():
        for i in range(60):
            with lock:
                made[0] += 1
                waiting.append(made[0] - len(seen))
            yield np.full((2, 2), i, np.uint8)

    def process(frames, first):
        assert all(int(f[0, 0]) == first + j for j, f in enumerate(frames))
        return [f + 1 for f in frames]

    n = stream_frames(source(), process, lambda f: seen.append(int(f[0, 0])), batch=4)
    assert n == 60 and seen == list(range(1, 61))
    # two batches queued on either side, one in hand, one frame in the sink, one being put
    assert max(waiting) <= 5 * 4 + 2

    def broken(frames, first):
        raise RuntimeError("correction failed")

    with pytest.raises(RuntimeError, match="correction failed"):
        stream_frames(source(), broken, lambda f: None, batch=4)

    def bad_sink(frame):
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        stream_frames(source(), process, bad_sink, batch=4)
