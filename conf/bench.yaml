# @package _global_
# Entry config of `python -m src.bench target=<name>`; each target is conf/target/<name>.yaml
# and runs src/benchmarks/<name>.py. Results print as a table and land in bench.json in the run
# folder.

# target: null, so that `python -m src.bench --help` works without one (the run then asks for it)
defaults:
  - _self_
  - target: null
  - paths: default
  - extras: default
  - hydra: default
  - optional local: default

task_name: bench
seed: 0
