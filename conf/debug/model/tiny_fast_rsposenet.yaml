# @package _global_
# FastRsPoseNet at the walk-through's size: 3 + 2 epochs (trainer.max_epochs follows model.phases)
model:
  log_images: 0
  phases:
    - {loss: pose, epochs: 3, lr: 1.0e-3}
    - {loss: epe, epochs: 2, lr: 1.0e-4}
