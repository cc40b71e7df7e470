# @package _global_
# Paper §4.4: the trained-on-TUM checkpoints on WHU-style sequences, without fine-tuning; PSNR /
# SSIM of the corrected vs GS images, EPE where a ground-truth flow exists, separately for
# rotation-dominant and pure-translation sequences, and Fig. 8 style figures.
#   python -m src.eval experiment=generalization_whu pose_ckpt=<ckpt> depth_ckpt=<ckpt>
# Real WHU data: whu.simulate=false whu.groups.<name>.root=<folder> (layout: conf/data/whu.yaml).

task_name: eval_whu
# an evaluation experiment: `python -m src.train experiment=generalization_whu` refuses it (and
# train's --help leaves it out)
eval_only: true
tags: ["paper", "generalization", "whu"]

whu:
  # record the groups' sequences with the simulator (format=whu) when they are absent
  simulate: true
  # network image size (W, H); null = the checkpoints' training size
  resolution: null
  # simulated recordings: frames per sequence, seed, raw camera size
  frames: 40
  seed: 7
  raw_resolution: [640, 512]
  # more record_dataset settings (e.g. imu: {gyro_noise_density: 0.0}, motion: {...})
  sim: {}
  # at most this many frames per sequence are evaluated (evenly spread); null = all
  max_frames: null
  # cv2.fisheye balance of the pinhole camera the sequences are undistorted to (0 = valid only)
  balance: 0.0
  # where the converted (processed-layout) sequences go, and their pack files
  processed_dir: ${paths.data_dir}/sim_whu/processed
  cache_dir: null
  # frames shown per sequence in the Fig. 8 figure, and the cv2.Canny thresholds of its edges
  figure_frames: 3
  canny: [120, 240]
  # motion groups: sequences of each (WHU-style folders) and the simulator preset that makes them
  groups:
    rotation:
      root: ${paths.data_dir}/sim_whu/rotation
      seqs: [1]
      preset: rotation
    translation:
      root: ${paths.data_dir}/sim_whu/translation
      seqs: [1]
      preset: translation

# the odometry check and DSO export belong to the TUM-style test sequences
odometry:
  enabled: false
