# @package _global_
# Simulated Table 2, IMU ablation "none": sim_table2_full with model.sensors=none.
defaults:
  - sim_table2_full

tags: ["sim_table2", "rsposenet", "none"]

model:
  sensors: none
