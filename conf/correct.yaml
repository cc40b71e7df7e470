# @package _global_
# Entry config of `python -m src.correct input=<recording> out_dir=<dir> method=gyro` (or
# method=network pose_ckpt=<ckpt> depth_ckpt=<ckpt>, method=smarsc with a VelocityNet checkpoint):
# corrects the rolling-shutter frames of a recording without ground truth. A rerun into the same
# out_dir skips the frames already written, and refuses frames made from other settings, inputs
# or networks (overwrite=true redoes them); one run at a time holds out_dir (a lock).

defaults:
  # the stream's options with their defaults, from src.inference.options.CorrectOptions, and
  # video_encoder from its VideoEncoder (stored in Hydra's ConfigStore by src/correct.py: one
  # home for each default)
  - correct_options
  # how to open the recording: format, calib, camera, the readout / offset / T_cam_imu
  # overrides and each reader's options (lens, gyro_log, imu_orientation, allow_stabilized,
  # image_topic, imu_topic, camera_info_topic, whu_layout), one node for every command, built
  # from the readers' option dataclasses (src/data/readers/options.py, stored by src/correct.py;
  # docs/formats.md lists them)
  - input_options
  - _self_
  - paths: default
  - extras: quiet
  - hydra: default
  - optional local: default

task_name: correct

# --multirun input=<a>,<b>,...: each recording one job into <out_dir>/<its name>, and a summary
# of the sweep (src/inference/sweep.py); hydra/launcher=submitit_local runs the jobs in parallel,
# hydra/launcher=submitit_slurm on a SLURM cluster
hydra:
  callbacks:
    sweep_summary:
      _target_: src.inference.sweep.SweepSummary

# the recording: dataset-seqN (TUM-RS dso/), a folder holding mav0/ (EuRoC / ASL), a WHU-style
# sequence folder, a video file, a ROS bag (.bag file, ROS 2 bag folder, .db3, .mcap), a folder
# with a recording.yaml (or that file) describing any other layout (docs/formats.md)
input: null
# where frames/<ns>.png, camera.yaml, times.txt, summary.json, settings.json go
out_dir: null
# delete what an earlier run wrote into out_dir (frames, exports, video, summary) and start
# afresh; false: resume, refusing frames made from other settings or inputs
overwrite: false
# the networks of method=network|smarsc: checkpoints or exports (.onnx, TorchScript .pt); the
# pose network may be the IMU-window model (model=imu_window, experiment=beyond_gyro_imu_window
# or its _causal variant): it reads the recording's accelerometer around each frame and skips
# the frames whose window (+-0.5 s, or the past 0.5 s) the IMU does not cover
pose_ckpt: null
depth_ckpt: null
# method=network with a checkpoint not given: the shipped networks (src/models/weights,
# docs/model-card.md; also by name: pose_ckpt=shipped:pose|shipped:pose_causal,
# depth_ckpt=shipped:depth): offline (the pose network reads the IMU +-0.5 s around each frame) |
# causal (the past 0.5 s only: streaming)
shipped: offline
# auto (from the file: .ckpt torch, .onnx onnx, .pt torchscript) | torch | onnx | torchscript
backend: auto
# autocast of the torch backend on CUDA: null | bf16 | fp16
autocast: null
# CPU threads of torch and onnxruntime; null = src.inference.run.default_threads (measured by
# python -m src.bench target=threads: 1 for method=gyro, one core less than the machine for the
# networks)
threads: null

# the timing used: stated (the calibration / the input keys' overrides, readout_s=...) |
# estimate (python -m src.calibrate on the recording first, its estimate replaces them) | check
# (estimate on a few windows, warn when the stated values are > 3 sigma off) | auto (check when
# it costs <= 10% of the run, else stated); docs/calibration.md
timing: auto
# settings of the estimate (keys of conf/calibrate.yaml) and of the check (check_windows,
# check_frames, check_sigmas, check_budget), e.g. calibration.offset_range_s=0.2
calibration: {}

# output camera. network/smarsc: the checkpoint's training camera (size and intrinsics fixed by
# it), except networks for any camera (the shipped ones) which take the recording's as gyro does.
# gyro: size [W, H] (null = the raw size) and intrinsics [fx, fy, cx, cy] (null = OpenCV's
# undistortion camera; balance 0 keeps valid pixels only, 1 the whole view)
size: null
intrinsics: null
balance: 0.0

# side by side MP4 (RS | corrected) as out_dir/video.mp4
video: false
# also write the corrected sequence for SLAM: euroc (out_dir/euroc: mav0/ + camchain, the IMU
# copied on the camera clock) | dso (out_dir/dso) | rosbag (a bag of the input's kind with every
# input topic and <image_topic>/rs_corrected) | rosbag1 | rosbag2 | mcap | video (an H.264
# out_dir/corrected.mp4) | a list of them | null
export: null
# export=video's libx264 settings: video_encoder.crf (18, visually lossless) and
# video_encoder.preset (ultrafast; veryfast .. slow: smaller files), composed in with
# `correct_options` (defaults and meanings: src.inference.options.VideoEncoder)
# simulated recordings only: PSNR / SSIM / EPE against the simulator's truth in summary.json
score: false
# quality without ground truth on tracked features (gyro residual at the timing used and at
# readout 0, homography residual of input and corrected frames, paired differences with a
# bootstrap interval) in summary.json; docs/calibration.md
quality: false

# write the corrected frames as out_dir/frames/<ns>.png; false (with export=video only): the
# video alone, no PNG (faster at full resolution: PNG writing is the dearest stage)
frames: true
# before the run, on a few frame pairs: does the gyro explain the tracked image motion at the
# stated axes and roughly the stated timing (src.inference.plausibility)? A failure is an error
# naming the likely causes; "off": not checked
check: "on"

# --- the stream's options ---
# Every field of src.inference.options.CorrectOptions (defaults and meanings there, composed in as
# `correct_options`) is a key of this config: method=gyro|network|smarsc, stamp_row, ref_row,
# batch_size, iters, max_imu_gap_s, device, exposure_ms, max_frames, progress,
# on_bad_frame=skip|stop (a frame whose image cannot be read), min_written=<share of the frames>
