# @package _global_
# One configuration repeated over seeds, for the mean and spread of its metrics:
#   python -m src.train --multirun sweep=seed_study experiment=paper_rsposenet data.root=...
#   python -m src.report logs/train/multiruns/<time>          # mean +- std over the seeds
hydra:
  sweeper:
    params:
      seed: 1,2,3,4,5
