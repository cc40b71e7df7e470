# @package _global_
# The image-only methods where one image shows the motion (docs/results/image_only.md): None and
# SMARSC on the cue-rich data (corridor scene, pan motion), Table 2's networks for twice its
# schedule (20 epochs); each test logs gyro integration on the same frames:
#   python -m src.train --multirun sweep=cue_rich
#   python -m src.report logs/train/multiruns/<time> --image-only --fit <image_only_fit sweep> \
#     --out docs/results
hydra:
  sweeper:
    params:
      experiment: cue_rich_none,cue_rich_smarsc
      seed: 1
