# @package _global_
# Simulated Table 2, the fast network variant's depth network (not in the paper): FastDepthNet
# on the same data as sim_table2_depth (RsDepthNet, 3 epochs). About 100x cheaper per image than
# RsDepthNet, so 12 epochs take less time than RsDepthNet's 3.
#   python -m src.train experiment=sim_table2_fast_depth seed=1
defaults:
  - sim_table2_base
  - override /model: fast_depthnet

tags: ["sim_table2", "fast", "depth"]

optimized_metric: val/loss

trainer:
  max_epochs: 12
