# The realistic-IMU Table 2 data (conf/data/sim_table2_realistic.yaml: 3 ms camera-IMU offset
# unknown to the processing, 0.5% gyro scale, 0.2 deg misalignment) processed with the timing
# estimated from one of its own recordings instead of the stated one: the rig is calibrated once,
# on training sequence 1, from its frames and gyroscope alone (issue 18), and every sequence is
# timed with that estimate (src.data.prepare.pipeline.PrepareOptions.timing_camchain):
#   python -m src.calibrate input=data/sim_table2_realistic/raw/dataset-seq1 out_dir=data/sim_table2_realistic/calibration_seq1
#   python -m src.train --multirun sweep=sim_table2_realistic_calibrated
# (the raw recordings are those of sim_table2_realistic: record them first, e.g. by its sweep).
# The scale and misalignment errors are not calibrated (the estimate covers the timing only).
defaults:
  - sim_table2_realistic
  - _self_

root: ${paths.data_dir}/sim_table2_realistic/processed_160x128_calibrated
prepare:
  timing_camchain: ${paths.data_dir}/sim_table2_realistic/calibration_seq1/camchain-imucam.yaml
