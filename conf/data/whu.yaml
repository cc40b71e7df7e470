# Test-only DataModule (src.data.datamodules.WhuDataModule): the paper tests TUM-trained networks
# on WHU without fine-tuning. Each sequence of raw_dir is converted once into the processed layout
# at `size` under `root` (undistorted images, LUT, row IMU, ground-truth row poses; the simulator's
# depth and flow where the recording has them, else unknown: no EPE on real WHU data).
#   python -m src.train experiment=<the checkpoint's> data=whu data.size=[W,H] train=false \
#     ckpt_path=<checkpoint>
_target_: src.data.datamodules.WhuDataModule
raw_dir: ${paths.data_dir}/whu
root: ${paths.data_dir}/whu_processed/${data.size[0]}x${data.size[1]}
# network input (W, H): the trained model's (320 x 256 paper, 160 x 128 quick start)
size: [320, 256]
# IMU channels in the samples: follows the model (none | acc | gyr | full)
sensors: ${oc.select:model.sensors,none}
# sequences to test; null = every one found
seqs: null
# cv2.fisheye balance of the pinhole camera the images are undistorted to (0 = valid pixels only)
balance: 0.0
# at most this many frames per sequence (evenly spread); null = all
max_frames: null
batch_size: 8
num_workers: 2
# pack files of the converted sequences; null = inside each sequence folder
cache_dir: null

# WHU-style rolling-shutter visual-inertial sequences (RS + GS images of the same instants, IMU,
# ground-truth poses, intrinsics and row delay).
# `layout:` tells src.data.whu.read_sequence where each item is and how it is written; the
# defaults are what `python -m src.simulate format=whu` writes. The real WHU RS-VI release could
# not be checked offline: compare every field below with a download before reading one.
layout:
  # sequence folder under the dataset root ({n} = sequence number)
  seq_dir: "seq{n:02d}"
  # image folders (relative to the sequence folder); same file names in both
  rs_images: rs/images
  gs_images: gs/images
  # image file name; {stamp} = frame time (RS first row) written in time_unit
  image_name: "{stamp}.png"
  # one line per frame; columns in file order ('t' = the stamp, '_' = ignored column)
  frames_file: frames.txt
  frames_columns: [t]
  # IMU samples, IMU frame; columns in file order ('_' = ignored column)
  imu_file: imu.txt
  imu_columns: [t, wx, wy, wz, ax, ay, az]
  # ground-truth poses; columns in file order (quaternion order matters: qw first or last)
  gt_file: groundtruth.txt
  gt_columns: [t, tx, ty, tz, qx, qy, qz, qw]
  # what the ground-truth pose is: T_world_imu | T_world_cam
  gt_pose: T_world_imu
  # calibration YAML and the key of each item in it
  calib_file: calib.yaml
  calib_keys:
    intrinsics: intrinsics # [fx, fy, cx, cy] in pixels
    distortion: distortion_coeffs # [k1, k2, k3, k4] equidistant
    resolution: resolution # [W, H]
    row_delay: row_delay # time between two rows, in row_delay_unit
    T_cam_imu: T_cam_imu # 4x4, maps IMU points into the camera
  # column separator of the text files: whitespace | "," | ...
  delimiter: whitespace
  comment: "#"
  # units: time s | ms | us | ns ; gyro rad/s | deg/s ; acc m/s^2 | g
  time_unit: s
  gyro_unit: rad/s
  acc_unit: m/s^2
  row_delay_unit: s
  # instant of the GS image of a frame: first_row (RS row 0's time) | mid_row (middle row)
  gs_instant: first_row
