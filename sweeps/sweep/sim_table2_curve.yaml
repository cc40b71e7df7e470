# @package _global_
# How the image-only network's EPE falls with the number of training frames (the Table 2 data,
# the same 10 epochs, so fewer frames also means fewer optimiser steps); the full set is the
# sim_table2 sweep's None job:
#   python -m src.train --multirun sweep=sim_table2_curve
#   python -m src.report <sim_table2 sweep> --table2 --curve logs/train/multiruns/<time> ...
hydra:
  sweeper:
    params:
      experiment: sim_table2_none
      data.train_frames: 40,80,160
      seed: 1
