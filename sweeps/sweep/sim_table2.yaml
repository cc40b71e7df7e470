# @package _global_
# Table 2 on simulated TUM-like data (docs/results/sim_table2.md): SMARSC, the IMU ablation
# (None, Acc., Gyr., Full), the gyro-prior RsPoseNet and RsDepthNet (the oracle row), each over
# two seeds; gyro integration is logged by every pose job's test. 14 jobs, <= 100 minutes on 2 CPU
# cores (sizes and why: conf/experiment/sim_table2_base.yaml, conf/data/sim_table2.yaml):
#   python -m src.train --multirun sweep=sim_table2
#   python -m src.report logs/train/multiruns/<time> --table2 --out docs/results
hydra:
  sweeper:
    params:
      experiment: sim_table2_smarsc,sim_table2_none,sim_table2_acc,sim_table2_gyr,sim_table2_full,sim_table2_gyro_prior,sim_table2_depth
      seed: 1,2
