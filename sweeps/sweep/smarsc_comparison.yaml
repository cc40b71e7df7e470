# @package _global_
# SMARSC (VelocityNet, constant velocity) against RsPoseNet with the full IMU (Table 2a).
#   python -m src.train --multirun sweep=smarsc_comparison data.root=<processed TUM-RS folder>
hydra:
  sweeper:
    params:
      experiment: paper_smarsc,paper_rsposenet
