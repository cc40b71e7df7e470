# The quick start's data: simulated TUM-RS-style sequences, recorded and processed into
# paths.data_dir on first use (src.sim.record_dataset, src.data.prepare.prepare_dataset), then reused.
# Size chosen for a 2-core CPU: processed 160x128 (the paper's 320x256 halved).
defaults:
  - tumrs
  - _self_

_target_: src.data.datamodules.SimTumRsDataModule

raw_dir: ${paths.data_dir}/sim_tumrs/raw
root: ${paths.data_dir}/sim_tumrs/processed_160x128
# record_dataset(raw_dir, **sim)
sim:
  seqs: [1, 2, 3]
  frames: 120
  seed: 0
  preset: handheld
  raw_resolution: [640, 512]
# prepare_dataset(raw_dir, root, **prepare)
prepare:
  resolution: [160, 128]
test_seqs: [2]
batch_size: 16
