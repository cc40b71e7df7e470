# @package _global_
# Entry config of `python -m src.export ckpt=<ckpt> format=onnx|torchscript out=<file>`: the
# checkpoint's network with a dynamic batch dimension and its input camera / sensors as metadata,
# for `python -m src.correct backend=onnx|torchscript pose_ckpt=<file> depth_ckpt=<file>`.

defaults:
  # the export's options with their defaults, from src.inference.options.ExportOptions (stored
  # in Hydra's ConfigStore by src/export.py: one home for each default)
  - export_options
  - _self_
  - paths: default
  - extras: default
  - hydra: default
  - optional local: default

task_name: export

# --- the export's options ---
# Every field of src.inference.options.ExportOptions (defaults and meanings there, composed in as
# `export_options`) is a key of this config: ckpt=<pose or depth checkpoint>,
# format=onnx|torchscript, out=<file> (null: the checkpoint's path with .onnx / .pt),
# opset=<ONNX opset> (null: the newest both onnx and torch support), dynamo=true|false (the
# torch.export-based ONNX exporter), check_batch=<images in the parity check after the export>,
# size=[W,H] (the image size to export a network for any camera at: the shipped ones)
