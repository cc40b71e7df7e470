# @package _global_
# The paper's IMU ablation (Table 2b): None / Acc. / Gyr. / Full, one job each.
#   python -m src.train --multirun sweep=imu_ablation data.root=<processed TUM-RS folder>
#   python -m src.report logs/train/multiruns/<time>          # -> the ablation table
# Same as: python -m src.train --multirun
#   experiment=paper_ablation_none,paper_ablation_acc,paper_ablation_gyr,paper_rsposenet
hydra:
  sweeper:
    params:
      experiment: paper_ablation_none,paper_ablation_acc,paper_ablation_gyr,paper_rsposenet
