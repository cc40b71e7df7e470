# @package _global_
# Entry config of `python -m src.eval pose_ckpt=<ckpt> depth_ckpt=<ckpt>` (paper §4.2-4.4).
# The models are rebuilt from their training run's .hydra/config.yaml, so only the data to test
# on is configured here (default: the simulated quick-start set, made when absent).

defaults:
  - _self_
  - data: sim_tumrs
  - paths: default
  - extras: default
  - hydra: default
  # e.g. experiment=generalization_whu (paper §4.4)
  - experiment: null
  - optional local: default

task_name: eval
tags: ["dev"]

# RsPoseNet or VelocityNet (SMARSC) checkpoint: the first method column; null = references only
pose_ckpt: null
# the lightning-hydra-template's generic name, accepted for pose_ckpt
ckpt_path: null
# RsDepthNet checkpoint (needed with depth=pred)
depth_ckpt: null
# pred: RsDepthNet's depth (the full pipeline) | gt: ground-truth depth (isolates the pose network)
depth: pred
# more pose checkpoints side by side (table columns), e.g. +compare.smarsc=<VelocityNet ckpt>
compare: {}
# reference methods that need no training: gyro (row gyroscope integrated from row 0,
# rotation-only flow) and oracle (ground-truth row poses with the depth in use)
references: [gyro, oracle]
# test sequences; null = data.test_seqs
seqs: null
# the IMU setting the pose checkpoint must have (none | acc | gyr | full); null = no check
sensors: null
# an IMU-window pose checkpoint (ImuWindowPoseNet, conf/model/imu_window.yaml) reads the IMU
# around each frame from the raw recordings the test sequences were processed from: the folder of
# their dataset-seqN folders; null = data.imu_window.raw_dir, else the simulated data's raw_dir
raw_dir: null
batch_size: 8
# torch device of the networks, the projection and the correction
device: cpu
# corrected GS images written as PNG: primary (first method) | all | none
save_images: primary
# seconds between processed rows for the gyro reference; null = from the data's prepare_meta.json
row_delay_s: null

# downstream check (paper §4.1/4.2 with DSO; here a monocular OpenCV VO scored with evo)
odometry:
  enabled: true
  # test sequence (null = the first) and its first `frames` frames (null = all), every `stride`
  seq: null
  frames: 60
  stride: 1
  # frame rate of the sequence (timestamps of the DSO export: original frame index / rate)
  frame_rate: 20.0
  # give each VO step the ground-truth length (monocular scale); false = unit steps
  gt_scale: true
  # write the corrected sequence in DSO's layout to dso/seqNN/, intrinsics in pixels or (true)
  # relative to the image size (both formats of DSO's camera.txt)
  dso_export: true
  dso_relative_intrinsics: false

seed: 12345
