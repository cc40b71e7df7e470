# @package _global_
# Simulated Table 2, IMU ablation "acc": sim_table2_full with model.sensors=acc.
defaults:
  - sim_table2_full

tags: ["sim_table2", "rsposenet", "acc"]

model:
  sensors: acc
