# @package _global_
# FastDepthNet at the walk-through's size: 2 epochs
trainer:
  max_epochs: 2
