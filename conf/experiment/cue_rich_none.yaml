# @package _global_
# The image-only None (RsPoseNet without IMU) of the simulated Table 2 (sim_table2_none: the same
# network and size) on the cue-rich data (conf/data/cue_rich.yaml), with its training-set
# EPE per epoch (model.train_epe, CSV logger): docs/results/image_only.md. Twice Table 2's
# schedule (20 epochs, the same learning rates and split): a cue has to be learned, not only a
# prior.
defaults:
  - sim_table2_none
  - override /data: cue_rich
  - override /logger: csv

tags: ["image_only", "cue_rich", "rsposenet", "none"]

model:
  train_epe: true
  phases:
    - {loss: pose, epochs: 12, lr: 1.0e-3}
    - {loss: epe, epochs: 8, lr: 1.0e-4}

trainer:
  max_epochs: 20
