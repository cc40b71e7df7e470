# The Table 2 data (conf/data/sim_table2.yaml: the same scenes, motion and images) recorded by an
# IMU with the calibration errors of a real rig, unknown to the processing (camchain.yaml states
# no time offset): a 3 ms camera-IMU time offset, 0.5% gyroscope scale-factor error and a 0.2
# degree axis misalignment (src.sim.config.ImuConfig).
defaults:
  - sim_table2
  - _self_

raw_dir: ${paths.data_dir}/sim_table2_realistic/raw
root: ${paths.data_dir}/sim_table2_realistic/processed_160x128
sim:
  imu:
    time_offset_s: 0.003
    time_offset_known: false
    gyro_scale_error: [0.005, 0.005, 0.005]
    gyro_misalignment_rad: [0.0035, -0.0035, 0.0]
