# @package _global_
# Entry config of `python -m src.calibrate input=<recording> out_dir=<dir>`: estimates the
# camera-IMU time offset, the rolling-shutter line delay and readout direction, the gyro bias and
# (when the recording has no T_cam_imu) the IMU-to-camera rotation from the recording's own
# images and gyroscope (docs/calibration.md). Writes out_dir/camchain-imucam.yaml (for
# `python -m src.correct calib=`), calibration.json, calibration.png; a recording that determines
# nothing is refused (exit 2) and nothing is written.

defaults:
  - _self_
  - paths: default
  - extras: default
  - hydra: default
  - optional local: default

task_name: calibrate

# the recording: any layout src.correct reads (TUM-RS dataset-seqN, EuRoC / ASL, WHU-style)
input: null
out_dir: null
format: auto
# EuRoC: the Kalibr camchain (null = the one *camchain*.yaml beside mav0/) and the camera
calib: null
# videos: the Gyroflow lens profile JSON (as src.correct's lens=)
lens: null
camera: cam0
whu_layout: null
# the stated calibration may be overridden as in src.correct (what cost_at_stated compares with)
row_delay_s: null
readout_s: null
timeshift_cam_imu: null
readout_direction: null
# the frame stamps' row: first | middle | exposure_start (null = the layout's)
stamp_row: null
exposure_ms: null

# the search: offset in stated +- offset_range_s (coarse grid step coarse_step_s, then refined);
# the signed line delay on line_delay_steps points from the frame interval bottom-to-top to the
# frame interval top-to-bottom (then refined)
offset_range_s: 0.1
coarse_step_s: 0.001
line_delay_steps: 41
estimate_line_delay: true
estimate_bias: true
# auto: search the 48 axis permutations (then refine) only when the recording has no T_cam_imu;
# true: always; false: never
estimate_rotation: auto
# rotation | epipolar | auto (epipolar when it explains the tracks much better: the camera
# translates, translation_ratio of the rotation cost's median residual)
model: auto
translation_ratio: 0.6
# frames used: from first_frame, at most `frames` (null = all)
first_frame: 0
frames: null
# windows of the per-window offsets (their spread; a clock drift is fitted when they span at
# least drift_min_span_s)
window_s: 3.0
min_window_pairs: 8
drift_min_span_s: 10.0
# refusals: fewest usable frame pairs / tracked points per pair, least image rotation per frame,
# least share of it the gyroscope must explain, largest uncertainty of each estimate
min_pairs: 5
min_points: 15
min_motion_px: 0.5
min_explained: 0.5
min_cost_depth: 0.02
max_offset_sigma_s: 0.025
max_line_delay_rel_sigma: 0.15
max_bias_sigma: 0.01
max_rotation_sigma_rad: 0.02
# Cauchy loss scale (pixels)
loss_scale_px: 1.0
# the tracker (OpenCV Shi-Tomasi corners + pyramidal Lucas-Kanade with a forward-backward check)
tracker:
  max_corners: 300
  quality: 0.01
  min_distance_px: 12.0
  win: 21
  levels: 4
  fb_max_px: 0.5
  border_px: 8
# torch threads (the cost is many small tensor operations: 1 is fastest on a shared machine)
threads: 1
progress: true

# the simulated study (python -m src.calibrate study=true): docs/results/calibration.md / .csv
# (src/inference/calibration_study.py); each case is kept in work_dir, so a rerun resumes
study: false
study_cfg:
  presets: [handheld, fast, rotation, translation]
  rotation_rich: [handheld, fast, rotation]
  seeds: [0, 1, 2]
  frames: 40
  raw_resolution: [640, 512]
  offset_max_s: 0.05
  readout_range_s: [0.010, 0.035]
  stated_readout_s: 0.03015
  score_frames: 6
  # torch threads (1: many small tensor operations, a shared machine)
  threads: 1
  work_dir: ${paths.data_dir}/calibration_study
  out: docs/results/calibration.md
  # estimation settings (keys above; empty = the defaults)
  calibration: {}
  # the real clip, opened by the project's reader (open: extra arguments of open_recording and
  # of src.correct: the lens profile beside the clip, its nearest published one)
  real:
    input: ${paths.root_dir}/../shared/data/real/karma.mp4
    open:
      lens: ${paths.root_dir}/../shared/data/real/gyroflow-lens-GoPro_HERO5_Black_Wide_NO-EIS_16by9.json
