# SMARSC baseline (Zhuang et al. 2019) as the paper re-implements it: VelocityNet predicts one
# 6-vector (the last row's pose), row poses follow by the constant-velocity model. No IMU.
# The paper trains it with the EPE loss but gives no schedule: one EPE phase here (our choice).
_target_: src.models.pose_module.RsPoseLitModule

# VelocityNet takes no IMU (the datamodule then serves none)
sensors: none
backbone: resnet34
backbone_weights: imagenet

net:
  _target_: src.models.components.velocitynet.VelocityNet
  backbone: ${..backbone}
  backbone_weights: ${..backbone_weights}

phases:
  - {loss: epe, epochs: 100, lr: 1.0e-4}

weight_decay: 0.0
num_groups: 128
log_images: 4
# also log the EPE of the training batches per epoch (train/epe: can it fit its training set?)
train_epe: false
