# A simulated setting with strong single-image cues for the image-only methods
# (docs/results/image_only.md): the corridor scene (src/sim/scene.py generate_corridor: pillars and
# doors along the walls, long straight vertical edges, a near-level camera looking along it) and
# the pan motion (src/sim/trajectory.py: a dominant slow yaw whose direction changes within each
# sequence, little pitch and roll, slow walking), so the lean of vertical edges in one RS image
# tells the yaw rate. Otherwise the Table 2 sizes (conf/data/sim_table2.yaml): 7 sequences of 72
# frames at 320 x 256 processed at 160 x 128, test sequences 2 and 7; its own sim seed.
defaults:
  - sim_table2
  - _self_

raw_dir: ${paths.data_dir}/cue_rich/raw
root: ${paths.data_dir}/cue_rich/processed_160x128
sim:
  seed: 30
  preset: pan
  scene: corridor
