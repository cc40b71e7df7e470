# @package _global_
# Beyond gyro integration (docs/results/beyond_gyro.md): ImuWindowPoseNet with the IMU of +-0.5 s
# around each frame and its causal variant (the 0.5 s before), on the simulated Table 2 data and
# seeds; each test logs gyro integration on the same frames. 4 jobs without an image network
# (~1-2 minutes each on 2 cores). The gyro prior and RsDepthNet are sweep=beyond_gyro_refs:
#   python -m src.train --multirun sweep=beyond_gyro
#   python -m src.train --multirun sweep=beyond_gyro_refs
#   python -m src.report logs/train/multiruns/<time> --beyond-gyro --refs <refs> \
#     --fresh sim_table2_fresh --realistic <realistic> --out docs/results
hydra:
  sweeper:
    params:
      experiment: beyond_gyro_imu_window,beyond_gyro_imu_window_causal
      seed: 1,2
