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

# the recording: dataset-seqN (TUM-RS dso/), a folder holding mav0/ (EuRoC / ASL), a WHU-style
# sequence folder, a video file, a ROS bag (.bag file, ROS 2 bag folder, .db3, .mcap)
input: null
# where frames/<ns>.png, camera.yaml, times.txt, summary.json go
out_dir: null
# auto | tumrs | euroc | whu | video | gcsv | rosbag1 | rosbag2 | mcap
format: auto
# EuRoC: the Kalibr camchain (null = the one *camchain*.yaml in the sequence folder or mav0/) and
# the camera (mav0/<camera>/ and the camchain block of the same name); a bag: the camchain (null =
# the one beside the bag, else its CameraInfo); a video: a camchain instead of lens=
calib: null
camera: cam0
# WHU-style: the layout (a YAML file with a layout: block; null = conf/data/whu.yaml)
whu_layout: null
# videos (format=video: an MP4 / MOV with the gyro in its metadata, GoPro; format=gcsv: any video
# with a Gyroflow .gcsv log, default <video stem>.gcsv beside it): the Gyroflow lens profile JSON,
# the .gcsv, the IMU axes -> camera axes (3 letters, e.g. YxZ; null = the camera model's, see
# docs/formats.md), correct a video the camera stabilised (refused by default)
lens: null
gyro_log: null
imu_orientation: null
allow_stabilized: false
# ROS bags (rosbag1 .bag, rosbag2 sqlite3, mcap): the topics (null = the only one of its kind)
image_topic: null
imu_topic: null
camera_info_topic: null
# camera-IMU transform (4 x 4 or 3 x 3, IMU points into the camera) replacing the calibration's
# (a bag calibrated by its CameraInfo needs it)
T_cam_imu: null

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
# copied on the camera clock) | dso (out_dir/dso) | rosbag (a bag of the input's kind with every
# input topic and <image_topic>/rs_corrected) | rosbag1 | rosbag2 | mcap | video (an H.264
# out_dir/corrected.mp4) | a list of them | null
export: null
# simulated recordings only: PSNR / SSIM / EPE against the simulator's truth in summary.json
score: false
progress: true
