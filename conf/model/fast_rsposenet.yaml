# The fast network variant's pose network (not in the paper; src/models/components/fastnet.py):
# the integrated gyroscope plus a per-frame constant-velocity residual (translation and residual
# rotation over the readout) from a five-stage strided CNN and the row IMU's statistics. Same
# phased training as RsPoseNet (conf/model/rsposenet.yaml).
_target_: src.models.pose_module.RsPoseLitModule

# the gyro prior needs the gyroscope: gyr | full
sensors: full

net:
  _target_: src.models.components.fastnet.FastRsPoseNet
  sensors: ${..sensors}
  # channels of the first conv stage (then 2, 4, 4, 8 times it) and of the MLP
  width: 16
  hidden: 64

phases:
  - {loss: pose, epochs: 50, lr: 1.0e-3}
  - {loss: epe, epochs: 50, lr: 1.0e-4}

weight_decay: 0.0
num_groups: 128
log_images: 4
