defaults:
  - model_checkpoint
  - model_summary
  - rich_progress_bar
  - _self_

model_checkpoint:
  dirpath: ${paths.output_dir}/checkpoints
  filename: "epoch_{epoch:03d}"
  monitor: ${optimized_metric}
  mode: min
  save_last: true
  auto_insert_metric_name: false

model_summary:
  max_depth: 2
