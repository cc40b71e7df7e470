# @package _global_
# Beyond gyro integration: the causal ImuWindowPoseNet: the IMU of the 0.5 s up to each frame's
# first row only (what a real-time correction has), otherwise beyond_gyro_imu_window.yaml.
defaults:
  - beyond_gyro_imu_window

tags: ["beyond_gyro", "imu_window", "causal"]

model:
  net:
    future_s: 0.0
