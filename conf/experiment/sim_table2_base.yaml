# @package _global_
# What every job of the simulated Table 2 shares (sweeps/sweep/sim_table2.yaml; the methods are
# the sim_table2_<method> experiments). Sized so that the whole sweep (6 methods + RsDepthNet for
# the oracle, 2 seeds: 14 jobs) fits in 100 minutes on 2 CPU cores:
# - data (conf/data/sim_table2.yaml): handheld motion, 7 sequences of 72 frames at 160 x 128
#   (the paper's 320 x 256 halved: a ResNet-18 step at 320 x 256 costs ~4x), test sequences 2 and
#   7, ~325 training frames;
# - ResNet-18 instead of ResNet-34 (about half the cost) and no ImageNet weights (unreachable
#   here; with them, `model.backbone_weights=<file>`);
# - batch 8 and 10 epochs (~410 optimiser steps): the pose models run at ~7-13 samples/s on one
#   core, ~6 minutes per job;
# - one torch thread per job: on a shared 2-core machine it is faster than two.
defaults:
  - override /data: sim_table2
  - override /trainer: cpu

tags: ["sim_table2"]

torch_threads: 1

trainer:
  max_epochs: 10
  gradient_clip_val: 1.0
  log_every_n_steps: 10
