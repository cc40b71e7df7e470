# @package _global_
# Entry config of `python -m src.train`. Groups compose in this order; later entries override
# earlier ones, and an `experiment=...` overrides everything above it (lightning-hydra-template).

defaults:
  - _self_
  - data: sim_tumrs
  - model: rsposenet
  - callbacks: default
  - logger: wandb # offline by default (logger.wandb.offline=false to sync live)
  - trainer: default
  - paths: default
  - extras: default
  - hydra: default
  # a whole experiment: conf/experiment/*.yaml; the default is the CPU quick start
  # (experiment=paper_rsposenet etc. for the paper's settings)
  - experiment: quickstart
  # hyper-parameter search (Optuna): conf/hparams_search/*.yaml
  - hparams_search: null
  # a ready multirun sweep: sweeps/sweep/*.yaml (python -m src.train --multirun sweep=imu_ablation)
  - sweep: null
  # a user's own machine paths, git-ignored: conf/local/default.yaml
  - optional local: default
  # debugging presets: conf/debug/{default,fdr,limit,overfit}.yaml
  - debug: null
  # the model part of a debug preset that shrinks the model (conf/debug/model/<debug>_<model>.yaml)
  - optional debug/model: ${debug}_${model}

# the name of the task; the run folder is logs/<task_name>/runs/<timestamp>
task_name: train

# free-form tags, also sent to the experiment tracker
tags: ["dev"]

# train and/or test in this run
train: true
test: true

# resume training from this checkpoint (e.g. logs/train/runs/.../checkpoints/last.ckpt); with
# train=false, the checkpoint that is tested (e.g. on WHU: data=whu)
ckpt_path: null

# seed of every random number generator (torch, numpy, python); null = not seeded
seed: 12345

# torch CPU threads of the training process (torch.set_num_threads); null = torch's default (one
# per core). On a busy shared machine one thread can be several times faster than two.
torch_threads: null

# the metric a sweeper (Optuna, multirun) minimises; returned by `main`
optimized_metric: val/epe

hydra:
  # sweeps/ holds the ready sweep definitions (group `sweep`)
  searchpath:
    - file://${oc.env:PROJECT_ROOT,.}/sweeps
