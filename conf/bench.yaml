# @package _global_
# Entry config of `python -m src.bench target=<name>`; each target is conf/target/<name>.yaml
# and runs src/benchmarks/<name>.py. Results print as a table and land in bench.json in the run
# folder.

# target: null, so that `python -m src.bench --help` works without one (the run then asks for it)
defaults:
  # how to open a recording: the input keys of src.correct and src.calibrate, one meaning
  # everywhere (src/data/readers/options.py, stored by src/bench.py; docs/formats.md)
  - input_options
  - _self_
  - target: null
  - paths: default
  - extras: default
  - hydra: default
  - optional local: default

task_name: bench
# a recording of your own, opened with the input keys above (`python -m src.bench
# target=calibrate input=<recording> lens=<profile>`): handed to the targets whose config has an
# `input:` key (their `input` and `open`); null: each target's own recordings
input: null
seed: 0
