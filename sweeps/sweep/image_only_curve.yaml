# @package _global_
# Why image-only learns nothing here, (a): the learning curve of None and SMARSC over the number
# of training frames at 160 x 128 (docs/results/image_only.md), every job the same 400 optimiser
# steps (conf/experiment/image_only_data_*.yaml). 6 jobs, about 30 minutes on one CPU core, plus
# about 10 minutes to record and process the 64 sequences on first use:
#   python -m src.train --multirun sweep=image_only_curve
#   python -m src.report <this multirun> --image-only --prior <motion_prior multirun> --out docs/results
hydra:
  sweeper:
    params:
      experiment: image_only_data_none,image_only_data_smarsc
      data.train_frames: 250,1000,4000
      seed: 1
