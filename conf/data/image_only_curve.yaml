# The image-only learning curve's data (sweeps/sweep/image_only_curve.yaml,
# docs/results/image_only.md): the Table 2 data (conf/data/sim_table2.yaml: handheld motion,
# 72-frame sequences recorded at 320 x 256 and processed at 160 x 128, sim seed 20, test
# sequences 2 and 7) with 64 sequences instead of 7, so that about 4,000 frames train. Sequences
# 1-7 are Table 2's own (a sequence depends only on the seed and its number), so the test
# frames are the same. The curve's jobs pick their training frames with data.train_frames.
defaults:
  - sim_table2
  - _self_

raw_dir: ${paths.data_dir}/image_only_curve/raw
root: ${paths.data_dir}/image_only_curve/processed_160x128
sim:
  seqs: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59, 60, 61, 62, 63, 64]
