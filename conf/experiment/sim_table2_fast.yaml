# @package _global_
# Simulated Table 2, the fast network variant's pose network (not in the paper): FastRsPoseNet,
# the gyro prior with a per-frame constant-velocity residual from a small CNN (full IMU), in the
# setting and with the schedule of sim_table2_full (pose loss 6 epochs at 1e-3, then EPE 4 epochs
# at 1e-4 from the best phase-1 weights). Its depth partner: sim_table2_fast_depth.
#   python -m src.train experiment=sim_table2_fast seed=1
defaults:
  - sim_table2_base
  - override /model: fast_rsposenet

tags: ["sim_table2", "fast", "gyro_prior"]

model:
  sensors: full
  phases:
    - {loss: pose, epochs: 6, lr: 1.0e-3}
    - {loss: epe, epochs: 4, lr: 1.0e-4}
