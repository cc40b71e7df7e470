# @package _global_
# The image-only learning curve (sweeps/sweep/image_only_curve.yaml, docs/results/image_only.md):
# Table 2's SMARSC (VelocityNet) (sim_table2_smarsc: the same network, size and 10-epoch schedule) trained on
# data.train_frames of the 64-sequence set (conf/data/image_only_curve.yaml). Every epoch draws
# 320 training frames (data.epoch_frames: about the 317 of Table 2), so every point of the curve
# takes the same 400 optimiser steps and differs only in how many distinct frames it sees. The
# CSV logger keeps the training-set EPE per epoch (model.train_epe).
defaults:
  - sim_table2_smarsc
  - override /data: image_only_curve
  - override /logger: csv

tags: ["image_only", "learning_curve", "smarsc"]

data:
  epoch_frames: 320

model:
  train_epe: true
