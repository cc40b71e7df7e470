# @package _global_
# `python -m src.train` (the default experiment): RsPoseNet with the full IMU on simulated data,
# trained in two phases on the CPU and tested on the held-out sequence: measured 346 s on 2 cores
# from a cold start, data included (docs/guide/walkthrough.md).
# Sized for that budget (the paper's settings: experiment=paper_rsposenet):
# - data (conf/data/sim_tumrs.yaml): 3 simulated sequences of 48 frames, processed at 160 x 128
#   (the paper's 320 x 256 halved); sequences 1 and 3 train (their middle 10% validates), 2 tests;
# - ResNet-18 (ImageNet weights where reachable, random init otherwise) instead of ResNet-34;
# - batch 4 and short phases (20 + 10 epochs, ~650 optimiser steps; the paper: ~11,500);
# - a short run needs a well-conditioned start: the LSTMs start with small weights and a high
#   forget-gate bias (near-zero poses, integrator-like memory over the rows), phase 1 runs at the
#   paper's 1e-3, phase 2 (EPE) at the paper's 1e-4, gradients clipped at 1 (the EPE loss has
#   rare large gradients);
# - one torch thread: on a busy shared 2-core machine it is several times faster than two
#   (torch_threads=2 on an idle one), and data loading stays in the main process.
defaults:
  - override /data: sim_tumrs
  - override /model: rsposenet
  - override /trainer: cpu

tags: ["quickstart"]

torch_threads: 1

model:
  backbone: resnet18
  # ImageNet weights where reachable, random init otherwise (said once); the paper's experiments
  # insist on ImageNet (model.backbone_weights=random to train them from scratch on purpose)
  backbone_weights: imagenet_or_random
  net:
    lstm_forget_bias: 5.0
    lstm_init_scale: 0.03
  phases:
    - {loss: pose, epochs: 20, lr: 1.0e-3}
    - {loss: epe, epochs: 10, lr: 1.0e-4}

trainer:
  gradient_clip_val: 1.0
  log_every_n_steps: 5

data:
  batch_size: 4
  num_workers: 0
