"""``python -m src.export``: ONNX and TorchScript files of RsPoseNet and RsDepthNet that give the
PyTorch numbers on real simulated input (a rendered RS frame resampled to the network camera and
the recording's own row IMU), and that ``src.correct`` runs in place of the checkpoints."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
import torch

from src.benchmarks.correct import random_checkpoints
from src.correct import correct
from src.data.images import read_gray
from src.data.recording import open_recording
from src.data.row_imu import row_imu
from src.data.undistort import build_undistortion
from src.export import export
from src.inference.backends import load_network
from src.inference.model_export import ExportError
from src.models.checkpoints import CheckpointError, safe_load_checkpoint, save_checkpoint
from src.models.export import default_opset, read_onnx_meta
from src.sim import record_dataset
from tests.conftest import compose_config

UNTRAINED = [{"loss": "pose", "epochs": 1, "lr": 1e-4}]  # phases of a never-trained module

RAW = (160, 128)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """A simulated EuRoC recording, random-weight checkpoints on its camera, and real inputs."""
    base = tmp_path_factory.mktemp("export")
    seq = record_dataset(
        base / "raw", seqs=(1,), frames=3, seed=3, raw_resolution=RAW, fmt="euroc", progress=False
    )[0]
    rec = open_recording(seq)
    und = build_undistortion(rec.camera, RAW)
    ckpts = random_checkpoints(base, und.camera_spec(), "resnet18")
    images = np.stack([und.apply(read_gray(p, RAW)) for p in rec.images[:2]])
    ref = int(rec.frame_ns[0])
    t0 = (rec.frame_ns[:2] - ref) * 1e-9
    times = t0[:, None] + np.arange(RAW[1]) * und.row_delay_s
    imu_s = (rec.imu.ns - ref) * 1e-9
    imu = row_imu(imu_s, rec.imu.gyro, rec.imu.acc, rec.camera.T_cam_imu[:3, :3], times)
    inputs = (
        torch.from_numpy(images)[:, None].float() / 255.0,
        torch.from_numpy(imu).float(),
        torch.full((2,), und.row_delay_s),
    )
    return {"base": base, "seq": seq, "ckpts": ckpts, "inputs": inputs}


def _export(tmp_path, ckpt, fmt, out, extra=()):
    cfg = compose_config(
        "export",
        [f"ckpt={ckpt}", f"format={fmt}", f"out={out}", "extras.print_config=false", *extra],
        output_dir=tmp_path / "hydra",
    )
    return export(cfg)


@pytest.fixture(scope="module")
def exported(setup):
    """Both networks in both formats, by the entry point (which also checks parity itself)."""
    out = {}
    for kind in ("pose", "depth"):
        for fmt, suffix in (("onnx", ".onnx"), ("torchscript", ".pt")):
            path = setup["base"] / f"{kind}{suffix}"
            out[kind, fmt] = (path, _export(setup["base"], setup["ckpts"][kind], fmt, path))
    return out


@pytest.mark.parametrize("kind", ["pose", "depth"])
def test_exports_match_pytorch_on_simulated_input(setup, exported, kind):
    ref = load_network(setup["ckpts"][kind], kind, "ckpt", backend="torch")
    expected = ref(*setup["inputs"])
    assert torch.isfinite(expected).all() and expected.abs().max() > 0
    for fmt in ("onnx", "torchscript"):
        path, written = exported[kind, fmt]
        assert written["kind"] == kind and written["input"]["width"] == RAW[0]
        assert written["max_abs_diff"] <= 1e-4
        net = load_network(path, kind, f"{kind}_ckpt")
        assert net.backend == fmt and net.sensors == ref.sensors and net.camera == ref.camera
        got = net(*setup["inputs"])
        diff = float((got - expected).abs().max())
        assert got.shape == expected.shape and diff <= 1e-4, (kind, fmt, diff)
        # a batch size other than the exported example's
        one = net(*(x[:1] for x in setup["inputs"]))
        assert float((one - expected[:1]).abs().max()) <= 1e-4
    path = exported[kind, "onnx"][0]
    meta = read_onnx_meta(path)
    assert meta["opset"] == default_opset(False)
    model = onnx.load(str(path))
    assert model.opset_import[0].version == meta["opset"]
    assert model.graph.input[0].type.tensor_type.shape.dim[0].dim_param == "batch"


def _prior_checkpoint(setup, path):
    """A gyro-prior RsPoseNet checkpoint with a non-zero residual head (as after training)."""
    from src.models.components.rsposenet import RsPoseNet
    from src.models.pose_module import RsPoseLitModule

    torch.manual_seed(1)
    module = RsPoseLitModule(RsPoseNet("resnet18", None, "gyr", gyro_prior=True), UNTRAINED)
    with torch.no_grad():
        for p in module.net.residual_head.parameters():
            p.normal_(0.0, 0.1)
    cam = load_network(setup["ckpts"]["pose"], "pose", "ckpt").camera
    return save_checkpoint(path, module, cam)


def test_gyro_prior_network_exports_with_row_delay_s(setup, tmp_path):
    """A gyro-prior RsPoseNet takes row_delay_s: the ONNX file has that input and gives PyTorch's
    poses (after a training step, so that the residual is not zero)."""
    ckpt = _prior_checkpoint(setup, tmp_path / "prior.ckpt")
    written = _export(tmp_path, ckpt, "onnx", tmp_path / "prior.onnx")
    assert written["inputs"] == ["image", "imu", "row_delay_s"] and written["max_abs_diff"] <= 1e-4
    ref = load_network(ckpt, "pose", "ckpt")
    net = load_network(tmp_path / "prior.onnx", "pose", "pose_ckpt")
    assert net.gyro_prior and ref.gyro_prior
    diff = float((net(*setup["inputs"]) - ref(*setup["inputs"])).abs().max())
    assert diff <= 1e-4


def _with_old_input_name(onnx_path, torchscript_path, out_dir):
    """The two files as the exporter wrote them before issue 30: the input row_delay_s was named
    row_dt (old name) in the graph and in the metadata record."""
    import json

    from src.models.export import META_KEY, read_torchscript

    old = "row_dt"  # old name (a line notes/rename_i30.sh leaves alone)
    model = onnx.load(str(onnx_path))
    for i in model.graph.input:
        i.name = old if i.name == "row_delay_s" else i.name
    for node in model.graph.node:
        node.input[:] = [old if n == "row_delay_s" else n for n in node.input]
    for entry in model.metadata_props:
        if entry.key == META_KEY:
            meta = json.loads(entry.value)
            meta["inputs"] = [old if n == "row_delay_s" else n for n in meta["inputs"]]
            entry.value = json.dumps(meta, sort_keys=True)
    onnx.save(model, str(out_dir / "old.onnx"))
    module, meta = read_torchscript(torchscript_path)
    meta["inputs"] = [old if n == "row_delay_s" else n for n in meta["inputs"]]
    torch.jit.save(
        module, str(out_dir / "old.pt"), _extra_files={f"{META_KEY}.json": json.dumps(meta)}
    )
    return out_dir / "old.onnx", out_dir / "old.pt"


def test_files_exported_under_the_old_input_name_still_run(setup, tmp_path, caplog):
    """An .onnx / .pt file exported before the rename (its input row_delay_s) is fed row_delay_s
    under that name, gives the same poses, and the log names the file."""
    ckpt = _prior_checkpoint(setup, tmp_path / "prior.ckpt")
    new_onnx, new_pt = tmp_path / "prior.onnx", tmp_path / "prior.pt"
    _export(tmp_path, ckpt, "onnx", new_onnx)
    _export(tmp_path, ckpt, "torchscript", new_pt)
    expected = load_network(ckpt, "pose", "ckpt")(*setup["inputs"])
    for path in _with_old_input_name(new_onnx, new_pt, tmp_path):
        caplog.clear()
        with caplog.at_level("WARNING", logger="src.inference.backends"):
            net = load_network(path, "pose", "pose_ckpt")
        said = [r.getMessage() for r in caplog.records]
        assert len(said) == 1 and str(path) in said[0] and "old input name" in said[0], said
        assert float((net(*setup["inputs"]) - expected).abs().max()) <= 1e-4, path
    caplog.clear()
    with caplog.at_level("WARNING", logger="src.inference.backends"):
        load_network(new_onnx, "pose", "pose_ckpt")
    assert not caplog.records  # a file of the current names: nothing to say


def test_correct_runs_exported_networks(setup, exported, tmp_path):
    pose, depth = exported["pose", "onnx"][0], exported["depth", "torchscript"][0]
    common = [f"input={setup['seq']}", "method=network", "progress=false", "max_frames=2"]
    cfg = compose_config(
        "correct",
        [*common, f"out_dir={tmp_path / 'o'}", f"pose_ckpt={pose}", f"depth_ckpt={depth}"],
        output_dir=tmp_path / "h",
    )
    s = correct(cfg)
    assert s["backend"] == "onnx" and s["frames_written"] == 2
    assert s["camera"]["chosen_by"] == "the training camera of pose.onnx"
    with pytest.raises(CheckpointError, match=r"depth_ckpt=.*pose\.onnx is an exported pose"):
        correct(
            compose_config(
                "correct",
                [*common, f"out_dir={tmp_path / 'x'}", f"pose_ckpt={pose}", f"depth_ckpt={pose}"],
                output_dir=tmp_path / "h2",
            )
        )


def test_export_reads_the_checkpoint_once(setup, tmp_path, monkeypatch):
    """src.export reads its checkpoint once (weights only): the kind, the export and the parity
    check share that read."""
    reads = []
    load = torch.load

    def counted(f, *args, **kwargs):
        reads.append((str(f), kwargs.get("weights_only")))
        return load(f, *args, **kwargs)

    monkeypatch.setattr(torch, "load", counted)
    ckpt = setup["ckpts"]["depth"]
    written = _export(tmp_path, ckpt, "torchscript", tmp_path / "d.pt")
    assert written["max_abs_diff"] <= 1e-5
    assert [r for r in reads if r[0] == str(ckpt)] == [(str(ckpt), True)]


def test_bad_export_settings(setup, tmp_path):
    with pytest.raises(ExportError, match=r"format must be one of \['onnx', 'torchscript'\]"):
        _export(tmp_path, setup["ckpts"]["depth"], "tflite", tmp_path / "d.x")
    with pytest.raises(CheckpointError, match=r"ckpt=.*nope\.ckpt: checkpoint file does not exist"):
        _export(tmp_path, tmp_path / "nope.ckpt", "onnx", tmp_path / "d.onnx")
    data = safe_load_checkpoint(setup["ckpts"]["depth"])
    data["hyper_parameters"]["model_spec"]["input"] = None
    torch.save(data, tmp_path / "nocam.ckpt")
    with pytest.raises(ExportError, match=r"records no input camera"):
        _export(tmp_path, tmp_path / "nocam.ckpt", "onnx", tmp_path / "d.onnx")


@pytest.mark.slow
def test_dynamo_exporter(setup, tmp_path):
    written = _export(
        tmp_path, setup["ckpts"]["pose"], "onnx", tmp_path / "p.onnx", ["dynamo=true"]
    )
    assert written["max_abs_diff"] <= 1e-4 and written["opset"] == default_opset(True)
    ref = load_network(setup["ckpts"]["pose"], "pose", "ckpt")
    net = load_network(tmp_path / "p.onnx", "pose", "pose_ckpt")
    one = [x[:1] for x in setup["inputs"]]  # another batch size than the export's example
    assert float((net(*one) - ref(*one)).abs().max()) <= 1e-4
