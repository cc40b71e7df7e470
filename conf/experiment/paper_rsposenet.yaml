# @package _global_
# The paper's RsPoseNet (Full IMU): ResNet-34 from ImageNet, 320x256 inputs, batch 32, pose loss
# 50 epochs at 1e-3 then the EPE loss 50 epochs at 1e-4 from the best phase-1 weights; test
# sequences 2 and 7, the middle 10% of the other sequences validate.
#   python -m src.train experiment=paper_rsposenet data.root=<processed folder>
defaults:
  - override /data: tumrs
  - override /model: rsposenet

tags: ["paper", "rsposenet", "full"]

# the paper's schedule is conf/model/rsposenet.yaml's `phases` (trainer.max_epochs follows)
model:
  sensors: full
  backbone: resnet34
  backbone_weights: imagenet

data:
  batch_size: 32
