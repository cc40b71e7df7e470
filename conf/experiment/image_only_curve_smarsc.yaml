# @package _global_
# Image-only diagnostics: the simulated Table 2's SMARSC job (sim_table2_smarsc, unchanged) with
# its training-set EPE logged per epoch (see image_only_curve_none.yaml).
defaults:
  - sim_table2_smarsc
  - override /logger: csv

tags: ["image_only", "smarsc", "curve"]

model:
  train_epe: true
