# @package _global_
# Entry config of `python -m src.export ckpt=<ckpt> format=onnx|torchscript out=<file>`: the
# checkpoint's network with a dynamic batch dimension and its input camera / sensors as metadata,
# for `python -m src.correct backend=onnx|torchscript pose_ckpt=<file> depth_ckpt=<file>`.

defaults:
  - _self_
  - paths: default
  - extras: default
  - hydra: default
  - optional local: default

task_name: export

# a pose (RsPoseNet / VelocityNet / ImuWindowPoseNet) or depth (RsDepthNet / FastDepthNet)
# checkpoint
ckpt: null
# onnx | torchscript
format: onnx
# the file to write (null = the checkpoint's path with .onnx / .pt)
out: null
# ONNX opset (null = the newest that the installed onnx and torch's exporter both support)
opset: null
# ONNX exporter: false = torch's TorchScript-based exporter (seconds), true = the
# torch.export-based one (tens of seconds; needs onnxscript)
dynamo: false
# images in the parity check run after the export
check_batch: 2
# [W, H]: the image size to export a network for any camera at (the shipped ones, which record no
# training camera): the exported graph takes that size only, and src.correct feeds it that size
size: null
