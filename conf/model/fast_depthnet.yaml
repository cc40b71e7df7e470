# The fast network variant's depth network (not in the paper; src/models/components/fastnet.py):
# a small U-Net (five strided 3x3 stages, bilinear upsampling with skips, softplus depth), masked
# L1 depth loss as RsDepthNet (conf/model/rsdepthnet.yaml). No IMU input.
_target_: src.models.depth_module.RsDepthLitModule

net:
  _target_: src.models.components.fastnet.FastDepthNet
  # channels of the first conv stage (then 2, 4, 4, 8 times it)
  width: 16
  # the depth (m) the untrained network starts near
  init_depth: 3.0

lr: 1.0e-3
weight_decay: 0.0
