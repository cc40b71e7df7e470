# @package _global_
# The IMU ablation at the quick start's size, on the simulated data (CPU, minutes per job):
#   python -m src.train --multirun sweep=quick_imu_ablation
#   python -m src.train --multirun sweep=quick_imu_ablation sweep.methods=[none,full] data.root=...
sweep:
  # the IMU inputs to compare (model.sensors): a subset runs fewer jobs
  methods: [none, acc, gyr, full]

hydra:
  sweeper:
    params:
      model.sensors: ${sweep_values:${sweep.methods}}
