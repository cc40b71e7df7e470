# @package _global_
# Image-only diagnostics (docs/results/image_only.md, sweeps/sweep/image_only_fit.yaml): the
# simulated Table 2's None job (sim_table2_none, unchanged) that also logs its EPE on the training
# batches (model.train_epe): the training-set curve that says whether it fits its training frames
# at all. The CSV logger keeps one row per epoch (csv/version_0/metrics.csv).
defaults:
  - sim_table2_none
  - override /logger: csv

tags: ["image_only", "rsposenet", "none", "curve"]

model:
  train_epe: true
