# @package _global_
# The shipped depth network (weights/MODEL_CARD.md): FastDepthNet for any camera, trained on the
# simulated rigs of conf/data/sim_rigs.yaml with the depth of a canonical camera as its output
# (model.net.canonical_focal_px: the depth of a camera of focal length fx is the output times
# fx / canonical_focal_px, so sizes and fields of view the network never saw are served).
#   python -m src.train experiment=shipped_depth
defaults:
  - override /data: sim_rigs
  - override /model: fast_depthnet
  - override /trainer: cpu

tags: ["shipped", "depth"]

optimized_metric: val/loss
torch_threads: 2

model:
  net:
    canonical_focal_px: 100.0

trainer:
  max_epochs: 12
  gradient_clip_val: 1.0
  log_every_n_steps: 10
