# @package _global_
# The walk-through's size as one preset, for trying an experiment, sweep or search in minutes on
# a CPU (not for results): python -m src.train debug=tiny data.root=<processed folder>
#   python -m src.train --multirun sweep=imu_ablation debug=tiny data.root=...
#   python -m src.train hparams_search=rsposenet_optuna debug=tiny data.root=...
# Unlike the other debug presets it keeps the run folders (logs/train/), the checkpoints and the
# loggers, so that src.report and the notebooks read its runs as they read full ones. What it
# shrinks of every model is below; the per-model part (conf/debug/model/tiny_<model>.yaml:
# ResNet-18 from random weights, 3 + 2 epochs, RsDepthNet 2) follows `model=` (conf/train.yaml's
# defaults).
defaults:
  # a CSV log in the run folder (no W&B run)
  - override /logger: csv

data:
  test_seqs: [2]
  batch_size: 4
  num_workers: 0

# only the best checkpoint (no resumable last.ckpt: 0.2 to 0.5 GB less per run)
callbacks:
  last_checkpoint: null

torch_threads: 1
