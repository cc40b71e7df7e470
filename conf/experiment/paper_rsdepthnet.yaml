# @package _global_
# The paper's RsDepthNet: masked L1 on the known depth, 100 epochs, Adam 1e-3, batch 32.
defaults:
  - override /data: tumrs
  - override /model: rsdepthnet

tags: ["paper", "rsdepthnet"]

# best checkpoints by the validation depth error
optimized_metric: val/loss

trainer:
  max_epochs: 100

data:
  batch_size: 32
