# @package _global_
# Optuna search over RsPoseNet's two-phase schedule (learning rates and where phase 1 ends),
# minimising val/epe:
#   python -m src.train hparams_search=rsposenet_optuna                 # on the quick-start data
#   python -m src.train hparams_search=rsposenet_optuna experiment=paper_rsposenet data.root=...
# Trials run one after another (n_jobs: 1); a failing trial (diverged loss, out of memory) is
# recorded as failed and the study goes on (max_failure_rate: 1.0). Each trial is its own run
# folder under logs/train/multiruns/<time>/<trial> and its own wandb run.

defaults:
  - override /hydra/sweeper: optuna

optimized_metric: val/epe

hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    # storage: sqlite:///logs/optuna.db keeps the study across invocations
    storage: null
    study_name: rsposenet_phases
    n_jobs: 1
    direction: minimize
    n_trials: 20
    max_failure_rate: 1.0
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 5
    params:
      model.phases.0.lr: tag(log, interval(1e-4, 3e-3))
      model.phases.1.lr: tag(log, interval(1e-5, 1e-3))
      # the epoch phase 1 hands over at; phase 2 keeps its length (trainer.max_epochs follows
      # model.phases)
      model.phases.0.epochs: range(2, 10)
