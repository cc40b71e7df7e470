# @package _global_
# RsPoseNet at the walk-through's size: ResNet-18 from random weights with the quick start's
# well-conditioned LSTM start and gradient clip, 3 + 2 epochs (trainer.max_epochs follows
# model.phases)
model:
  backbone: resnet18
  backbone_weights: random
  log_images: 0
  net:
    lstm_forget_bias: 5.0
    lstm_init_scale: 0.03
  phases:
    - {loss: pose, epochs: 3, lr: 1.0e-3}
    - {loss: epe, epochs: 2, lr: 1.0e-4}

trainer:
  gradient_clip_val: 1.0
