# @package _global_
# Simulated Table 2, the gyro-prior RsPoseNet (not in the paper): each row's rotation is the
# integrated gyroscope composed with a learned residual that starts at zero (so the untrained
# model is the gyro-integration reference); translation learned. Full IMU, same schedule as Full.
defaults:
  - sim_table2_full

tags: ["sim_table2", "rsposenet", "gyro_prior"]

model:
  net:
    gyro_prior: true
