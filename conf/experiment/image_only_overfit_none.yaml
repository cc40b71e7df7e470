# @package _global_
# Image-only diagnostics: can None (RsPoseNet without IMU) fit 8 frames? The Table 2 data and
# network (sim_table2_none) on 8 training frames (data.train_frames, evenly spread over the
# training split), validated on those same 8 frames (data.val_on_train) every 10 epochs, one EPE
# phase of 200 epochs at 1e-3 (200 optimiser steps of the whole set). A model and loss that work
# end far below the frames' input EPE; one that stays near it cannot even memorise them.
defaults:
  - sim_table2_none
  - override /logger: csv

tags: ["image_only", "rsposenet", "none", "overfit"]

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
