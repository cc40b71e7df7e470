# The quick start's data: simulated TUM-RS-style sequences, recorded and processed into
# paths.data_dir on first use (src.sim.record_dataset, src.data.prepare.prepare_dataset), then
# reused. Sized for a 2-core CPU (about 3 minutes): 3 sequences x 48 frames recorded at 320 x 256
# and processed at 160 x 128 (the paper's 320 x 256 halved).
defaults:
  - tumrs
  - _self_

_target_: src.data.datamodules.SimTumRsDataModule

raw_dir: ${paths.data_dir}/sim_tumrs/raw
root: ${paths.data_dir}/sim_tumrs/processed_160x128
# the simulated-data folder: data are recorded and processed only for a root inside it (any other
# root must exist: a mistyped path is an error, never a fresh simulated set); null = the folder
# holding raw_dir (here data/sim_tumrs)
sim_dir: null
# record_dataset(raw_dir, **sim)
sim:
  seqs: [1, 2, 3]
  frames: 48
  seed: 0
  preset: handheld
  raw_resolution: [320, 256]
  progress: true
# prepare_dataset(raw_dir, root, **prepare)
prepare:
  resolution: [160, 128]
  # fixed-point iterations of the GS1 image (for viewing only; training does not read it)
  correction_iters: 2
test_seqs: [2]
batch_size: 4
num_workers: 0
