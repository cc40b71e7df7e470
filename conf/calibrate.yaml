# @package _global_
# Entry config of `python -m src.calibrate input=<recording> out_dir=<dir>`: estimates the
# camera-IMU time offset, the rolling-shutter row delay and readout direction, the gyro bias and
# (when the recording has no T_cam_imu) the IMU-to-camera rotation from the recording's own
# images and gyroscope (docs/calibration.md). Writes out_dir/camchain-imucam.yaml (for
# `python -m src.correct calib=`), calibration.json, calibration.png; a recording that determines
# nothing is refused (exit 2) and nothing is written.

defaults:
  # how to open the recording: the same keys as src.correct (src/data/readers/options.py,
  # stored by src/calibrate.py; docs/formats.md)
  - input_options
  - _self_
  - paths: default
  # the console a person reads: the config tree goes to the run folder (.hydra/), not the
  # console (extras.print_config=true prints it), as in src.correct
  - extras: quiet
  - hydra: default
  - optional local: default

task_name: calibrate

# the recording: any layout src.correct reads (TUM-RS, EuRoC / ASL, WHU-style, a video, a bag, a
# recording.yaml); the stated calibration may be overridden as in src.correct (readout_s=...,
# timeshift_cam_imu=..., calib=...: what cost_at_stated compares with)
input: null
out_dir: null
# the frame stamps' row: first | middle | exposure_start (null = the layout's)
stamp_row: null
exposure_ms: null

# the search: offset in stated +- offset_range_s (coarse grid step coarse_step_s, then refined);
# the signed row delay on row_delay_steps points from the frame interval bottom-to-top to the
# frame interval top-to-bottom (then refined)
offset_range_s: 0.1
coarse_step_s: 0.001
row_delay_steps: 41
estimate_row_delay: true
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
max_row_delay_rel_sigma: 0.15
max_bias_sigma: 0.01
max_rotation_sigma_rad: 0.02
# a refinement of the axis permutation further than this is refused (IMUs are mounted along the
# camera's axes to a degree or two; the permutation is then used as it is)
max_rotation_refinement_deg: 2.0
# at most this many tracked points of a frame pair enter the cost (evenly thinned; null = all)
max_points_per_pair: 100
# Cauchy loss scale (pixels)
loss_scale_px: 1.0
# the uncertainty: the refinement repeated with each of this many blocks of consecutive frame
# pairs left out, their spread added to the sigma in quadrature (errors neighbouring pairs share;
# docs/calibration.md "Uncertainty"); 0: off
jackknife_blocks: 4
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
# (src/studies/calibration_study.py); each case's recording, tracks and true-timing EPE are kept
# in work_dir (a rerun re-estimates from them)
study: false
study_cfg:
  # the seeds of each motion preset (a case: one preset, one seed)
  cases:
    handheld: [0, 1, 2, 3, 4, 5, 6, 7]
    fast: [0, 1, 2, 3, 4, 5, 6, 7]
    rotation: [0, 1, 2, 3, 4, 5, 6, 7]
    translation: [0, 1]
  rotation_rich: [handheld, fast, rotation]
  frames: 32
  raw_resolution: [480, 384]
  offset_max_s: 0.05
  readout_range_s: [0.008, 0.040]
  # the gyro noise, bias and bias random walk times these (BMI160 model, twice it), by seed
  noise_scales: [1.0, 2.0]
  # the IMU rotation is estimated (permutation search + refinement) in every n-th seed
  rotation_every: 3
  score_frames: 4
  # the timing=check settings measured (src.correct's defaults)
  check_windows: 3
  check_frames: 10
  check_sigmas: 3.0
  check_floor_offset_s: 0.0001
  check_floor_readout: 0.01
  # torch threads (1: many small tensor operations, a shared machine)
  threads: 1
  work_dir: ${paths.data_dir}/calibration_study
  out: docs/results/calibration.md
  # estimation settings (keys above; empty = the defaults)
  calibration: {}
  # the real clip, opened by the project's reader (open: extra arguments of open_recording and
  # of src.correct: the lens profile beside the clip, its nearest published one)
  real:
    input: ${paths.root_dir}/samples/karma.mp4
    # the calibration's time goal (s) and whether src.correct quality=true runs with the stated
    # and the estimated timing
    goal_s: 60.0
    quality: true
    open:
      lens: ${paths.root_dir}/samples/gyroflow-lens-GoPro_HERO5_Black_Wide_NO-EIS_16by9.json
