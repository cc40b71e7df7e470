# @package _global_
# The references of docs/results/beyond_gyro.md and error_budget.md on the same data: the
# gyro-prior RsPoseNet (its parts) and RsDepthNet (the second column: the full pipeline with
# predicted depth), Table 2's own experiments, one seed (the ResNet and DispNet jobs are the
# expensive ones: ~5 minutes each on an idle 2-core machine):
#   python -m src.train --multirun sweep=beyond_gyro_refs
hydra:
  sweeper:
    params:
      experiment: sim_table2_gyro_prior,sim_table2_depth
      seed: 1
