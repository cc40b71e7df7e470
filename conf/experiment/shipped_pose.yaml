# @package _global_
# The shipped pose network (weights/MODEL_CARD.md): ImuWindowPoseNet (conf/model/imu_window.yaml)
# trained on the simulated rigs of conf/data/sim_rigs.yaml. Each row's rotation is the integrated
# gyroscope and its translation the velocity learned from the IMU around the frame times the
# row's time: no image input, so it serves any camera (and bottom-to-top readouts, whose rows'
# times are negative). The lever arm is each recording's own: the window's specific force is moved
# to the camera centre with its T_cam_imu (model.net.lever_arm: calibration with
# data.imu_window.lever_arm: true; src.correct does the same with the user's calibration).
#   python -m src.train experiment=shipped_pose            (offline: +-0.5 s of IMU)
#   python -m src.train experiment=shipped_pose model.net.future_s=0 \
#       tags='[shipped,pose,causal]'                        (causal: the past 0.5 s only)
defaults:
  - override /data: sim_rigs
  - override /model: imu_window
  - override /trainer: cpu

tags: ["shipped", "pose"]

torch_threads: 2

model:
  net:
    lever_arm: calibration

data:
  imu_window:
    past_s: ${model.net.past_s}
    future_s: ${model.net.future_s}
    rate_hz: ${model.net.rate_hz}
    raw_dir: null
    lever_arm: true

trainer:
  gradient_clip_val: 1.0
  log_every_n_steps: 10
