# ImuWindowPoseNet (not in the paper; src/models/components/imu_window_posenet.py): each row's
# rotation is the integrated row gyroscope (the gyro-integration reference's), its translation the
# camera's velocity at the first row times the row's time, the velocity learned from the IMU
# around the frame (dead-reckoned accelerometer, learned weights and lever arm). Needs the data's
# IMU window with the same past_s / future_s / rate_hz (data.imu_window).
_target_: src.models.pose_module.RsPoseLitModule

# the network uses the gyroscope and the accelerometer of each row
sensors: full
# no image backbone (recorded for the reports only)
backbone: null
backbone_weights: null

net:
  _target_: src.models.components.imu_window_posenet.ImuWindowPoseNet
  past_s: 0.5
  future_s: 0.5
  rate_hz: 200.0
  knots: 24
  lever_arm: true
  gravity: 9.81

phases:
  - {loss: pose, epochs: 6, lr: 1.0e-2}
  - {loss: epe, epochs: 4, lr: 1.0e-3}

weight_decay: 0.0
num_groups: 128
log_images: 4
train_epe: false
