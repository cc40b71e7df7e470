# The Table 2 data (sweeps/sweep/sim_table2.yaml): simulated TUM-RS-style sequences with the
# handheld (TUM-like, rotation-dominant) motion, recorded and processed into paths.data_dir on
# first use, then reused. Sized for a 2-core CPU:
# - 7 sequences of 72 frames (3.6 s each at 20 Hz), recorded at 320 x 256 and processed at
#   160 x 128 (the paper's 320 x 256 halved: its input EPE of ~5.8 px becomes ~2.9 px here);
# - sequences 2 and 7 test (the paper's test roles); 1, 3, 4, 5, 6 train, their middle 10%
#   validates: ~325 training frames (the paper: 7,362);
# - its own sim seed, so no test sequence is one the quick start trains on.
defaults:
  - sim_tumrs
  - _self_

raw_dir: ${paths.data_dir}/sim_table2/raw
root: ${paths.data_dir}/sim_table2/processed_160x128
sim:
  seqs: [1, 2, 3, 4, 5, 6, 7]
  frames: 72
  seed: 20
  preset: handheld
  raw_resolution: [320, 256]
  progress: true
prepare:
  resolution: [160, 128]
  correction_iters: 2
test_seqs: [2, 7]
train_seqs: null
batch_size: 8
num_workers: 0
# a learning curve over the data size: keep this many training frames (null = all)
train_frames: null
