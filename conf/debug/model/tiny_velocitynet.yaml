# @package _global_
# VelocityNet (SMARSC) at the walk-through's size: ResNet-18 from random weights, one 3-epoch EPE
# phase (trainer.max_epochs follows model.phases)
model:
  backbone: resnet18
  backbone_weights: random
  log_images: 0
  phases:
    - {loss: epe, epochs: 3, lr: 1.0e-4}
