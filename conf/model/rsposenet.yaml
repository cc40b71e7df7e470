# RsPoseNet (paper §3.2): ResNet body, five PoseConv blocks, 1x1 conv + tanh, two stacked LSTMs
# (6 units) over the rows fed with each row's IMU. Trained in phases (paper: pose loss 50 epochs at
# 1e-3, then the EPE loss 50 epochs at 1e-4, starting from the best phase-1 weights).
_target_: src.models.pose_module.RsPoseLitModule

# IMU input: none | acc | gyr | full (the datamodule serves these channels: data.sensors follows)
sensors: full
# resnet34 (paper) | resnet18 (quick runs)
backbone: resnet34
# initial backbone weights: "imagenet" (torchvision's; the run stops with a message when they are
# not reachable), a local file (torchvision ResNet state_dict), "random", or "imagenet_or_random"
backbone_weights: imagenet

net:
  _target_: src.models.components.rsposenet.RsPoseNet
  backbone: ${..backbone}
  backbone_weights: ${..backbone_weights}
  sensors: ${..sensors}
  # the fixed IMU input factors are RsPoseNet's (gyro_scale 1, acc_scale 1/9.81: keeps gravity
  # from saturating the LSTM); ++model.net.acc_scale=<f> changes one
  # initial forget-gate bias of the LSTMs (1.0 = Keras' unit_forget_bias, as the authors' code)
  lstm_forget_bias: 1.0
  # factor on the LSTMs' initial weights (1.0 = PyTorch's default init)
  lstm_init_scale: 1.0
  # not in the paper (default off): each row's rotation = the integrated gyroscope composed with a
  # learned residual that starts at zero (needs sensors gyr or full); translation stays learned
  gyro_prior: false

# training phases, in order; epochs past their sum continue the last phase
phases:
  - {loss: pose, epochs: 50, lr: 1.0e-3}
  - {loss: epe, epochs: 50, lr: 1.0e-4}

weight_decay: 0.0
# sequence ids of the per-sequence metrics must be below this
num_groups: 128
# validation/test examples sent to an image-capable logger (W&B)
log_images: 4
# also log the EPE of the training batches per epoch (train/epe: can it fit its training set?)
train_epe: false
