# W&B Bayesian search over the two phases' learning rates and the phase-1 length, minimising
# val/epe (the W&B counterpart of hparams_search=rsposenet_optuna):
#   wandb sweep sweeps/wandb/lr_search.yaml   then   wandb agent <sweep id>
program: src/train.py
project: imu-rs-correction
method: bayes
metric:
  name: val/epe
  goal: minimize
parameters:
  model.phases.0.lr:
    distribution: log_uniform_values
    min: 1.0e-4
    max: 3.0e-3
  model.phases.1.lr:
    distribution: log_uniform_values
    min: 1.0e-5
    max: 1.0e-3
  model.phases.0.epochs:
    distribution: int_uniform
    min: 2
    max: 9
  logger.wandb.offline:
    value: false
command:
  - ${env}
  - python
  - -m
  - src.train
  - ${args_no_hyphens}
