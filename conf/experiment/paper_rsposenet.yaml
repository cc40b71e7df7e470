# @package _global_
# The paper's RsPoseNet (Full IMU): ResNet-34 from ImageNet, 320x256 inputs, batch 32, pose loss
# 50 epochs at 1e-3 then the EPE loss 50 epochs at 1e-4 from the best phase-1 weights; test
# sequences 2 and 7, the middle 10% of the other sequences validate.
#   python -m src.train experiment=paper_rsposenet data.root=<processed folder>
defaults:
  - override /data: tumrs
  - override /model: rsposenet

tags: ["paper", "rsposenet", "full"]

model:
  sensors: full
  backbone: resnet34
  backbone_weights: imagenet
  phases:
    - {loss: pose, epochs: 50, lr: 1.0e-3}
    - {loss: epe, epochs: 50, lr: 1.0e-4}

trainer:
  max_epochs: 100

data:
  batch_size: 32
