# @package _global_
# The IMU ablation at the quick start's size, on the simulated data (CPU, minutes per job):
#   python -m src.train --multirun sweep=quick_imu_ablation
hydra:
  sweeper:
    params:
      model.sensors: none,acc,gyr,full
