# @package _global_
# SMARSC (VelocityNet) of the simulated Table 2 (sim_table2_smarsc) on the cue-rich data
# (conf/data/cue_rich.yaml), with its training-set EPE per epoch: docs/results/image_only.md.
defaults:
  - sim_table2_smarsc
  - override /data: cue_rich
  - override /logger: csv

tags: ["image_only", "cue_rich", "smarsc"]

model:
  train_epe: true
