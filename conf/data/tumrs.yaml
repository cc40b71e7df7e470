# A processed folder (docs/formats.md: seqN/cam1/...), e.g. the authors' published set
# or the output of `python -m src.prepare raw_dir=<raw TUM-RS> out_dir=<folder>`.
# The paper's split: test sequences 2 and 7; of the others, frames 45%..55% validate.
_target_: src.data.datamodules.ProcessedDataModule

root: ${paths.data_dir}/tumrs_processed
# IMU channels in the samples: follows the model (none | acc | gyr | full)
sensors: ${oc.select:model.sensors,none}
test_seqs: [2, 7]
# training/validation sequences; null = every sequence that is not a test sequence
train_seqs: null
val_range: [0.45, 0.55]
batch_size: 32
# validation/test batch size; null = batch_size
eval_batch_size: null
# keep at most this many training frames, evenly spread (learning curves); null = all
train_frames: null
# validate on the training frames instead of the validation split (an overfit test, e.g. with
# train_frames=8: can the model fit those frames?)
val_on_train: false
# draw this many training frames per epoch (smaller sets repeat in fresh permutations), so runs
# on sets of different sizes take the same optimiser steps; null = every frame once per epoch
epoch_frames: null
# the IMU around each frame, for models that need it (src/data/imu_window.py):
# {past_s, future_s, rate_hz, raw_dir (null = the simulated data's raw_dir)}; null = none
imu_window: null
num_workers: 2
pin_memory: false
# where the one-time per-sequence pack files (memory-mapped .npy) go; null = seqN/cam1/packed/
cache_dir: null
# serve the GS1 images in validation/test batches (image logging to W&B)
with_gs: true
