# The motion-prior experiment's data (sweeps/sweep/motion_prior.yaml,
# docs/results/image_only.md): the Table 2 sizes (conf/data/sim_table2.yaml: 7 sequences of 72
# frames recorded at 320 x 256 and processed at 160 x 128, test sequences 2 and 7) with the
# walk_pan motion (src/sim/trajectory.py: a steady 1.5 rad/s turn about the camera's vertical
# axis, the same way in every sequence, and a 1 rad/s handheld shake on top), so the motion has a
# consistent non-zero mean as handheld datasets do; its own sim seed.
defaults:
  - sim_table2
  - _self_

raw_dir: ${paths.data_dir}/motion_prior/raw
root: ${paths.data_dir}/motion_prior/processed_160x128
sim:
  seed: 40
  preset: walk_pan
