# @package _global_
# The motion-prior experiment (sweeps/sweep/motion_prior.yaml, docs/results/image_only.md):
# Table 2's None (RsPoseNet without IMU) (sim_table2_none: the same network, size and schedule) trained and tested on
# motion with a consistent non-zero mean (conf/data/motion_prior.yaml: the walk_pan motion).
defaults:
  - sim_table2_none
  - override /data: motion_prior
  - override /logger: csv

tags: ["image_only", "motion_prior", "none"]

model:
  train_epe: true
