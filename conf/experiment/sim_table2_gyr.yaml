# @package _global_
# Simulated Table 2, IMU ablation "gyr": sim_table2_full with model.sensors=gyr.
defaults:
  - sim_table2_full

tags: ["sim_table2", "rsposenet", "gyr"]

model:
  sensors: gyr
