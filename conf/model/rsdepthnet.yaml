# RsDepthNet (DispNet-style encoder-decoder), masked L1 depth loss; paper: 100 epochs, Adam 1e-3,
# batch 32. No IMU input (data.sensors follows model.sensors).
_target_: src.models.depth_module.RsDepthLitModule

net:
  _target_: src.models.components.rsdepthnet.RsDepthNet

lr: 1.0e-3
weight_decay: 0.0
