# @package _global_
# The image-only None (RsPoseNet without IMU) of the simulated Table 2 (sim_table2_none: the same
# network, schedule and size) on the cue-rich data (conf/data/cue_rich.yaml), with its training-set
# EPE per epoch (model.train_epe, CSV logger): docs/results/image_only.md.
defaults:
  - sim_table2_none
  - override /data: cue_rich
  - override /logger: csv

tags: ["image_only", "cue_rich", "rsposenet", "none"]

model:
  train_epe: true
