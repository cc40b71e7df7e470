# @package _global_
# SMARSC (VelocityNet) of the simulated Table 2 (sim_table2_smarsc) on the cue-rich data
# (conf/data/cue_rich.yaml), with its training-set EPE per epoch: docs/results/image_only.md.
# Twice Table 2's schedule (20 epochs, the same learning rates and split), as cue_rich_none.yaml.
defaults:
  - sim_table2_smarsc
  - override /data: cue_rich
  - override /logger: csv

tags: ["image_only", "cue_rich", "smarsc"]

model:
  train_epe: true
  phases:
    - {loss: epe, epochs: 12, lr: 1.0e-3}
    - {loss: epe, epochs: 8, lr: 1.0e-4}

trainer:
  max_epochs: 20
