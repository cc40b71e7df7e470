# Two checkpoints per run (sizes: docs/guide/configs.md, "Where outputs go"):
# - checkpoints/best.ckpt: the weights (and hyper-parameters) of the epoch with the lowest
#   ${optimized_metric}: what src.eval, `train=false ckpt_path=` and the final test use;
# - checkpoints/last.ckpt: the latest epoch with the optimiser and phase state, to resume from.
defaults:
  - model_checkpoint
  - last_checkpoint
  - model_summary
  - rich_progress_bar
  - _self_

model_checkpoint:
  dirpath: ${paths.output_dir}/checkpoints
  filename: best
  monitor: ${optimized_metric}
  mode: min
  save_last: false
  save_weights_only: true
  auto_insert_metric_name: false

last_checkpoint:
  dirpath: ${paths.output_dir}/checkpoints

model_summary:
  max_depth: 2
