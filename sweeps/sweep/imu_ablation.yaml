# @package _global_
# The paper's IMU ablation (Table 2b): RsPoseNet (experiment=paper_rsposenet) with each IMU input
# (None / Acc. / Gyr. / Full), one job each, on your data:
#   python -m src.train --multirun sweep=imu_ablation data.root=<processed TUM-RS folder>
#   python -m src.train --multirun sweep=imu_ablation sweep.methods=[none,full] debug=tiny data.root=...
#   python -m src.report logs/train/multiruns/<time>          # -> the ablation table
# The same jobs as: python -m src.train --multirun
#   experiment=paper_ablation_none,paper_ablation_acc,paper_ablation_gyr,paper_rsposenet
# (each paper_ablation_<x> is paper_rsposenet with model.sensors=<x>). Job folders:
# <n>_model.sensors-<x>.
defaults:
  - override /experiment: paper_rsposenet

sweep:
  # the IMU inputs to compare (model.sensors): a subset runs fewer jobs
  methods: [none, acc, gyr, full]

hydra:
  sweeper:
    params:
      model.sensors: ${sweep_values:${sweep.methods}}
