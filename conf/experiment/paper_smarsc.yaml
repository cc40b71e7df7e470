# @package _global_
# The SMARSC baseline (VelocityNet + constant velocity), trained with the EPE loss; the paper gives
# no schedule for it: 100 epochs at 1e-4 (our choice), ResNet-34 from ImageNet, batch 32.
defaults:
  - override /data: tumrs
  - override /model: velocitynet

tags: ["paper", "smarsc"]

model:
  phases:
    - {loss: epe, epochs: 100, lr: 1.0e-4}

trainer:
  max_epochs: 100

data:
  batch_size: 32
