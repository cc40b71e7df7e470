# @package _global_
# The gyro prior and gyro integration (logged by its test) on the realistic-IMU data timed by the
# estimate of `python -m src.calibrate` (conf/data/sim_table2_realistic_calibrated.yaml), over the
# Table 2 seeds, against the same with the stated timing (sweep=sim_table2_realistic):
#   python -m src.calibrate input=data/sim_table2_realistic/raw/dataset-seq1 out_dir=data/sim_table2_realistic/calibration_seq1
#   python -m src.train --multirun sweep=sim_table2_realistic_calibrated
#   python -m src.report <sim_table2_realistic sweep> --estimated-timing <this sweep> --out docs/results
hydra:
  sweeper:
    params:
      experiment: sim_table2_gyro_prior
      data: sim_table2_realistic_calibrated
      seed: 1,2
