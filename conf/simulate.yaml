# @package _global_
# Entry config of `python -m src.simulate out_dir=data/sim_raw seqs=[1,2,3] frames=120 seed=0
# preset=handheld raw_resolution=[1280,1024]`: simulated TUM-RS-style recordings
# (docs/formats.md) plus the exact truth in dataset-seqN/sim/ (src.sim.SimTruth).
# Invalid settings fail before anything is written; a rerun completes an interrupted recording.
#
# Every field of src.sim.config.SimConfig (src/sim/config.py: defaults and meanings there,
# composed in as `sim_config`) is a key of this config, e.g. frames=40 preset=rotation
# raw_resolution=[640,512] format=whu readout_s=0.02 workers=2 imu.gyro_noise_density=0
# mocap.rate_hz=240 motion.rot_rate_rms=1.5.
#
# The camera (docs/simulator.md, "Cameras"): raw_resolution=[W,H] of any aspect; fov_deg=<cam1's
# horizontal field of view, degrees> (null: the TUM rig's 97.68); distortion_model=equidistant
# (the TUM lens) | radtan (format=euroc, the bags and gcsv only); distortion=[k1,k2,k3,k4] or
# [k1,k2,p1,p2] (null: the TUM rig's, equidistant only), e.g. raw_resolution=[640,360]
# fov_deg=110 format=euroc distortion_model=radtan distortion=[-0.25,0.06,0,0].

defaults:
  # the simulator's settings with their defaults, from src.sim.config.SimConfig (stored in
  # Hydra's ConfigStore by src/simulate.py: one home for each default)
  - sim_config
  - _self_
  - paths: default
  - extras: default
  - hydra: default
  - optional local: default

task_name: simulate

# root folder: dataset-seq<N>/dso/... (format=tumrs), dataset-seq<N>/mav0/... (format=euroc),
# <layout.seq_dir>/... (format=whu) or a ROS bag dataset-seq<N>/seq<N>.bag (format=rosbag1) /
# dataset-seq<N>/seq<N>/ (format=rosbag2 sqlite3 | mcap) with camchain-imucam.yaml beside it
out_dir: ${paths.data_dir}/sim_raw

# motion.gyro_log=<file>: replay a recorded gyroscope as the camera's rotation (any recording
# `python -m src.calibrate input=` opens, or a Gyroflow .gcsv), from the log's first sample for as
# many frames as it covers (`frames` at most); the preset's translation is kept
# (+motion.trans_speed_rms=0 for none); the room is textured with `photos` (a folder or an image;
# default for a replay: samples/phone-cc9pro-car/frames). docs/simulator.md, "Replayed motion".
motion:
  gyro_log: null
  # the replay from this many seconds after the log's first sample, played this many times
  # faster (rates x speed, times / speed: a faster hand from a real one)
  gyro_log_start_s: 0.0
  gyro_log_speed: 1.0
