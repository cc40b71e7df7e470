# Simulated sequences of many rigs (src.data.datamodules.rigs.SimRigsDataModule): the training
# set of the shipped models (weights/MODEL_CARD.md), which serve any camera. 12 rigs drawn from
# random.seed (processed sizes 128 x 96 .. 256 x 192 of aspects 1 to 1.75, recorded at twice
# that; horizontal field of view 70-120 deg; readout 8-40 ms; IMU 100-1000 Hz; the BMI160 noise
# times 0.5-2; handheld, slow, fast and pan motion), 2 sequences each (sequences 1-24); the last
# rig's sequences test. Recorded and processed into paths.data_dir on first use (~10 minutes on
# 2 cores), then reused.
defaults:
  - tumrs
  - _self_

_target_: src.data.datamodules.SimRigsDataModule

raw_dir: ${paths.data_dir}/sim_rigs/raw
root: ${paths.data_dir}/sim_rigs/processed
sim_dir: null
# rigs given one by one ({seqs: [...], sim: {...}, prepare: {resolution: [W, H]}}), then the
# random ones (src.data.datamodules.rigs.random_rigs)
rigs: []
random:
  count: 12
  seqs_per_rig: 2
  first_seq: 1
  seed: 29
  # processed [W, H] sizes drawn from (multiples of 32; recorded at raw_scale times them)
  sizes: [[128, 96], [160, 128], [192, 128], [224, 128], [160, 160], [256, 192], [224, 160]]
  raw_scale: 2
  # horizontal field of view (deg; null: the TUM rig's lens), readout (ms), IMU rate (Hz),
  # IMU noise (times the BMI160's): ranges drawn from
  fov_deg: [70.0, 120.0]
  readout_ms: [8.0, 40.0]
  imu_rate_hz: [100.0, 1000.0]
  noise_scale: [0.5, 2.0]
  presets: [handheld, handheld, slow, fast, pan]
# settings every rig shares (record_dataset / prepare_dataset keywords)
sim:
  frames: 48
  seed: 29
  progress: true
prepare:
  correction_iters: 2
test_seqs: [23, 24]
batch_size: 8
num_workers: 0
