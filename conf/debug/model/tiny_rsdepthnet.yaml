# @package _global_
# RsDepthNet at the walk-through's size: 2 epochs
trainer:
  max_epochs: 2
