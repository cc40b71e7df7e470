# @package _global_
# ImuWindowPoseNet (both windows) against gyro integration (logged by its test) when the IMU has
# calibration errors unknown to the processing (conf/data/sim_table2_realistic.yaml), over the
# Table 2 seeds:
#   python -m src.train --multirun sweep=beyond_gyro_realistic
hydra:
  sweeper:
    params:
      experiment: beyond_gyro_imu_window,beyond_gyro_imu_window_causal
      data: sim_table2_realistic
      seed: 1,2
