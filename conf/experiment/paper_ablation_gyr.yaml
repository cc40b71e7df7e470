# @package _global_
# The paper's IMU ablation "gyr" (Table 2b): RsPoseNet as in paper_rsposenet with sensors=gyr.
defaults:
  - paper_rsposenet

tags: ["paper", "rsposenet", "gyr"]

model:
  sensors: gyr
