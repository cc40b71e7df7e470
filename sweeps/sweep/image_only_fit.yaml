# @package _global_
# Do the image-only methods learn at all here (docs/results/image_only.md)? None and SMARSC of the
# simulated Table 2 with their training-set EPE per epoch (the 10-epoch Table 2 schedule), and
# each fitted to 8 frames (200 epochs); 4 jobs, seed 1:
#   python -m src.train --multirun sweep=image_only_fit
#   python -m src.report <cue-rich sweep> --image-only --fit logs/train/multiruns/<time> --out docs/results
hydra:
  sweeper:
    params:
      experiment: image_only_curve_none,image_only_curve_smarsc,image_only_overfit_none,image_only_overfit_smarsc
      seed: 1
