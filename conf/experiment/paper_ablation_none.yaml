# @package _global_
# The paper's IMU ablation "none" (no IMU input at all) (Table 2b): RsPoseNet as in paper_rsposenet with sensors=none.
defaults:
  - paper_rsposenet

tags: ["paper", "rsposenet", "none"]

model:
  sensors: none
