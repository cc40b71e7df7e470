# @package _global_
# Simulated Table 2, SMARSC: VelocityNet (one velocity per image, constant-velocity row poses, no
# IMU), trained with the EPE loss only as the paper does; the same 10 epochs as the others, split
# like their learning rates (6 epochs at 1e-3, then 4 at 1e-4 from the best weights).
defaults:
  - sim_table2_base
  - override /model: velocitynet

tags: ["sim_table2", "smarsc"]

model:
  backbone: resnet18
  backbone_weights: null
  phases:
    - {loss: epe, epochs: 6, lr: 1.0e-3}
    - {loss: epe, epochs: 4, lr: 1.0e-4}
