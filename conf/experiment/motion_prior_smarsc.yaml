# @package _global_
# The motion-prior experiment (sweeps/sweep/motion_prior.yaml, docs/results/image_only.md):
# Table 2's SMARSC (VelocityNet) (sim_table2_smarsc: the same network, size and schedule) trained and tested on
# motion with a consistent non-zero mean (conf/data/motion_prior.yaml: the walk_pan motion).
defaults:
  - sim_table2_smarsc
  - override /data: motion_prior
  - override /logger: csv

tags: ["image_only", "motion_prior", "smarsc"]

model:
  train_epe: true
