# @package _global_
# Entry config of `python -m src.eval`.

defaults:
  - _self_
  - data: sim_tumrs
  - model: rsposenet
  - callbacks: null
  - logger: null
  - trainer: default
  - paths: default
  - extras: default
  - hydra: default
  - experiment: null
  - optional local: default
  - debug: null

task_name: eval
tags: ["dev"]

# the checkpoint to evaluate (required)
ckpt_path: ???
seed: 12345
