# @package _global_
# Why image-only learns nothing here, (b): None and SMARSC trained and tested on motion with a
# consistent non-zero mean (conf/data/motion_prior.yaml; docs/results/image_only.md), two seeds.
# 4 jobs, about 20 minutes on one CPU core:
#   python -m src.train --multirun sweep=motion_prior
hydra:
  sweeper:
    params:
      experiment: motion_prior_none,motion_prior_smarsc
      seed: 1,2
