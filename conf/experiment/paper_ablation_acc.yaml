# @package _global_
# The paper's IMU ablation "acc" (Table 2b): RsPoseNet as in paper_rsposenet with sensors=acc.
defaults:
  - paper_rsposenet

tags: ["paper", "rsposenet", "acc"]

model:
  sensors: acc
