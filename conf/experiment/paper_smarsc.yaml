# @package _global_
# The SMARSC baseline (VelocityNet + constant velocity), trained with the EPE loss; the paper gives
# no schedule for it: 100 epochs at 1e-4 (our choice), ResNet-34 from ImageNet, batch 32.
defaults:
  - override /data: tumrs
  - override /model: velocitynet

tags: ["paper", "smarsc"]

# the schedule is conf/model/velocitynet.yaml's `phases` (trainer.max_epochs follows)
data:
  batch_size: 32
