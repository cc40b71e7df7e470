# @package _global_
# `python -m src.train` (the default experiment): RsPoseNet with the full IMU on simulated data,
# two phases, on the CPU, in at most ~15 minutes on 2 cores from a cold start (data included).
# Sized for that budget: processed 160x128 images, ResNet-18, a few hundred frames, short phases.
# The paper's settings: experiment=paper_rsposenet.
defaults:
  - override /data: sim_tumrs
  - override /model: rsposenet
  - override /trainer: cpu

tags: ["quickstart"]

model:
  backbone: resnet18
  phases:
    - {loss: pose, epochs: 8, lr: 1.0e-3}
    - {loss: epe, epochs: 4, lr: 1.0e-4}

trainer:
  max_epochs: 12

data:
  batch_size: 16
  num_workers: 2
