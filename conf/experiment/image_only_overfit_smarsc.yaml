# @package _global_
# Image-only diagnostics: can SMARSC (VelocityNet) fit 8 frames? As image_only_overfit_none.yaml
# with the Table 2 SMARSC network (sim_table2_smarsc).
defaults:
  - sim_table2_smarsc
  - override /logger: csv

tags: ["image_only", "smarsc", "overfit"]

data:
  train_frames: 8
  val_on_train: true

model:
  train_epe: true
  phases:
    - {loss: epe, epochs: 200, lr: 1.0e-3}

trainer:
  max_epochs: 200
  check_val_every_n_epoch: 10
