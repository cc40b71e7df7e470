# Sequences never trained on, for testing the Table 2 checkpoints on new recordings
# (docs/results/beyond_gyro.md): the Table 2 settings (conf/data/sim_table2.yaml: handheld motion,
# 72 frames at 320 x 256 processed at 160 x 128) with another scene seed (21) and sequence numbers
# of their own (11, 12), so their metric keys never mix with the Table 2 test sequences 2 and 7.
# Every frame tests.
defaults:
  - sim_table2
  - _self_

raw_dir: ${paths.data_dir}/sim_table2_fresh/raw
root: ${paths.data_dir}/sim_table2_fresh/processed_160x128
sim:
  seqs: [11, 12]
  seed: 21
test_seqs: [11, 12]
