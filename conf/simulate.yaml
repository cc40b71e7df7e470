# @package _global_
# Entry config of `python -m src.simulate out_dir=data/sim_raw seqs=[1,2,3] frames=120 seed=0
# preset=handheld raw_resolution=[1280,1024]`: simulated TUM-RS-style recordings
# (specs/tumrs-raw-format.md) plus the exact truth in dataset-seqN/sim/ (src.sim.SimTruth).
# Invalid settings fail before anything is written; a rerun completes an interrupted recording.

defaults:
  - _self_
  - paths: default
  - extras: default
  - hydra: default
  - optional local: default

task_name: simulate

# root folder: dataset-seq<N>/dso/... (format=tumrs), dataset-seq<N>/mav0/... (format=euroc) or
# <layout.seq_dir>/... (format=whu)
out_dir: ${paths.data_dir}/sim_raw
# sequence numbers (each has its own scene and path, deterministic in seed and N)
seqs: [1, 2, 3]
# frames per sequence (20 Hz)
frames: 120
seed: 0
# motion: handheld (rotation-dominant shaking) | rotation | translation | slow | fast
preset: handheld
# raw size [W, H] of both cameras; aspect 5:4 (the TUM rig is 1280 x 1024); intrinsics scale
raw_resolution: [1280, 1024]
# tumrs (dataset-seqN/dso/) | euroc (dataset-seqN/mav0/ + camchain-imucam.yaml: the RS camera as
# cam0, with its Kalibr line_delay) | whu (layout of conf/data/whu.yaml `layout:`)
format: tumrs
# frame rate (Hz) and rolling-shutter readout of one image (s; row delay = readout_s / H);
# null = the TUM sensor's 1024 x 29.4737 us (~30.18 ms) at every raw size
fps: 20.0
readout_s: null
# exposure written to times.txt (ms); no motion blur is rendered
exposure_ms: 1.5
# 2x2 supersampling of pixels on geometric edges (textures are always mipmapped)
supersample_edges: true
progress: true
# rendering processes (frames in parallel; each takes seconds to start, so this pays off on
# an otherwise idle machine: workers=2 on 2 free cores) and torch threads in each (1 is fastest
# on a busy machine); fewer than 8 frames per worker left render in this process
workers: 1
threads: 1
# scene: boxes and thin panels in the room; objects stay this far from the camera path (m)
n_boxes: 7
n_panels: 4
min_depth_m: 0.5

# IMU (BMI160 datasheet figures); set the noise and bias entries to 0 for a perfect IMU
imu:
  rate_hz: 200.0
  gyro_noise_density: 1.2e-4 # rad/s/sqrt(Hz)
  acc_noise_density: 1.8e-3 # m/s^2/sqrt(Hz)
  gyro_bias_init_std: 5.0e-3 # rad/s, constant offset per sequence
  acc_bias_init_std: 5.0e-2 # m/s^2
  gyro_bias_rw: 2.0e-5 # rad/s^2/sqrt(Hz), random walk
  acc_bias_rw: 1.0e-3 # m/s^3/sqrt(Hz)
  margin_s: 0.5 # samples before the first / after the last frame
  # calibration errors of a real rig (0 = perfectly calibrated; src.sim.config.ImuConfig):
  # camera-IMU clock offset, Kalibr's timeshift_cam_imu (t_imu = t_cam + shift; e.g. 0.003), and
  # whether camchain.yaml states it (false: it says 0, the offset is unknown to the user)
  time_offset_s: 0.0
  time_offset_known: false
  # gyroscope scale-factor error per axis (fractional, e.g. 0.005 = 0.5%) and the axis-angle of
  # a small rotation between the body axes and the gyro's sensing axes (rad); a number = all axes
  gyro_scale_error: [0.0, 0.0, 0.0]
  gyro_misalignment_rad: [0.0, 0.0, 0.0]

# motion capture of T_world_imu
mocap:
  rate_hz: 120.0
  pos_noise_std: 1.0e-3 # m
  rot_noise_std: 2.0e-3 # rad
  # sequences N with N % trim_every == 0 start/end trim_range_s inside the frames (0 = never)
  trim_every: 2
  trim_range_s: [0.03, 0.12]
  margin_s: 0.5

# overrides of the preset's motion statistics (src.sim.trajectory.MotionSpec), e.g.
# motion: {rot_rate_rms: 1.5, trans_speed_rms: 0.2}
motion: {}
