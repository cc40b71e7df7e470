# https://lightning.ai/docs/pytorch/stable/api/lightning.pytorch.callbacks.EarlyStopping.html
early_stopping:
  _target_: lightning.pytorch.callbacks.EarlyStopping
  monitor: ${optimized_metric}
  min_delta: 0.0
  patience: 10
  mode: min
  check_finite: true
