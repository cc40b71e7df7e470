# @package _global_
# Beyond gyro integration (docs/results/beyond_gyro.md): ImuWindowPoseNet (conf/model/imu_window.yaml)
# on the simulated Table 2 data and schedule length (10 epochs, batch 8, one torch thread), with
# the IMU from 0.5 s before to 0.5 s after each frame's first row (an offline correction: the IMU
# after the frame is used). Its test logs gyro integration on the same frames, as every pose job.
# Learning rates 1e-2 then 1e-3: ~30 parameters from a physical prior, no image network.
defaults:
  - sim_table2_base
  - override /model: imu_window

tags: ["beyond_gyro", "imu_window"]

data:
  imu_window:
    past_s: ${model.net.past_s}
    future_s: ${model.net.future_s}
    rate_hz: ${model.net.rate_hz}
    raw_dir: null
