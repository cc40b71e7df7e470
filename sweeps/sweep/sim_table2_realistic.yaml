# @package _global_
# The gyro prior against gyro integration (logged by its test) when the IMU has calibration
# errors (conf/data/sim_table2_realistic.yaml), over the Table 2 seeds:
#   python -m src.train --multirun sweep=sim_table2_realistic
#   python -m src.report <sim_table2 sweep> --table2 --realistic logs/train/multiruns/<time> ...
hydra:
  sweeper:
    params:
      experiment: sim_table2_gyro_prior
      data: sim_table2_realistic
      seed: 1,2
