# @package _global_
# Entry config of `python -m src.correct input=<recording> out_dir=<dir> method=gyro` (or
# method=network pose_ckpt=<ckpt> depth_ckpt=<ckpt>, method=smarsc with a VelocityNet checkpoint):
# corrects the rolling-shutter frames of a recording without ground truth. A rerun into the same
# out_dir skips the frames already written.

defaults:
  - _self_
  - paths: default
  - extras: default
  - hydra: default
  - optional local: default

task_name: correct

# the recording: dataset-seqN (TUM-RS dso/), a folder holding mav0/ (EuRoC / ASL) or a WHU-style
# sequence folder
input: null
# where frames/<ns>.png, camera.yaml, times.txt, summary.json go
out_dir: null
# auto | tumrs | euroc | whu
format: auto
# EuRoC: the Kalibr camchain (null = the one *camchain*.yaml in the sequence folder or mav0/) and
# the camera (mav0/<camera>/ and the camchain block of the same name)
calib: null
camera: cam0
# WHU-style: the layout (a YAML file with a layout: block; null = conf/data/whu.yaml)
whu_layout: null

# gyro: integrated gyroscope, rotation-only warp (no checkpoint, no depth)
# network: RsDepthNet + RsPoseNet with the recording's IMU | smarsc: RsDepthNet + VelocityNet
method: gyro
pose_ckpt: null
depth_ckpt: null
# auto (from the file: .ckpt torch, .onnx onnx, .pt torchscript) | torch | onnx | torchscript
backend: auto
# torch device of the networks, the projection and the correction; autocast: null | bf16 | fp16
# (torch backend on CUDA)
device: cpu
autocast: null
# CPU threads of torch and onnxruntime (null = their defaults, one per core; method=gyro: 1 torch
# thread, as its image reading and writing threads need the other cores); on a machine busy with
# other jobs 1 can be many times faster (python -m src.bench target=correct target.threads=1)
threads: null

# timing. The frame stamp is the capture time of: first (row 0: TUM-RS, EuRoC/Kalibr, WHU) |
# middle (the middle row) | exposure_start (start of row 0's exposure); null = the layout's default
stamp_row: null
# exposure (ms) of every frame for stamp_row=exposure_start when the recording lists none
exposure_ms: null
# the corrected frame is a global-shutter image at the capture time of row 0 (first) or of the
# middle row (middle); it is named and stamped with that time
ref_row: first
# overrides of the calibration: seconds between two raw rows, or the whole readout
# (= row delay x (rows - 1)); Kalibr's timeshift_cam_imu (t_imu = t_cam + shift, seconds)
row_delay_s: null
readout_s: null
timeshift_cam_imu: null
# top_to_bottom | bottom_to_top (null = the calibration's: top_to_bottom unless it says otherwise)
readout_direction: null
# the timing used: stated (the calibration / overrides above) | estimate (python -m src.calibrate
# on the recording first, its estimate replaces them) | check (estimate on a few windows, warn
# when the stated values are > 3 sigma off) | auto (check when it costs <= 10% of the run, else
# stated); docs/calibration.md
timing: auto
# settings of the estimate (keys of conf/calibrate.yaml) and of the check (check_windows,
# check_frames, check_sigmas, check_budget), e.g. calibration.offset_range_s=0.2
calibration: {}

# output camera. network/smarsc: the checkpoint's training camera (size and intrinsics fixed by
# it). gyro: size [W, H] (null = the raw size) and intrinsics [fx, fy, cx, cy] (null = OpenCV's
# undistortion camera; balance 0 keeps valid pixels only, 1 the whole view)
size: null
intrinsics: null
balance: 0.0

# frames per batch, fixed-point iterations of the flow inversion, largest IMU gap in a readout
batch_size: 4
iters: 4
max_imu_gap_s: 0.05
# correct only the first N frames (null = all)
max_frames: null

# side by side MP4 (RS | corrected) as out_dir/video.mp4
video: false
# also write the corrected sequence for SLAM: euroc (out_dir/euroc: mav0/ + camchain, the IMU
# copied on the camera clock) | dso (out_dir/dso) | [euroc, dso] | null
export: null
# simulated recordings only: PSNR / SSIM / EPE against the simulator's truth in summary.json
score: false
# quality without ground truth on tracked features (gyro residual at the timing used and at
# readout 0, homography residual of input and corrected frames, paired differences with a
# bootstrap interval) in summary.json; docs/calibration.md
quality: false
progress: true
