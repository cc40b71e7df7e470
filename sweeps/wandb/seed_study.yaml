# W&B sweep repeating RsPoseNet (full IMU) over seeds:
#   wandb sweep sweeps/wandb/seed_study.yaml   then   wandb agent <sweep id>
program: src/train.py
project: imu-rs-correction
method: grid
metric:
  name: val/epe
  goal: minimize
parameters:
  experiment:
    value: paper_rsposenet
  seed:
    values: [1, 2, 3, 4, 5]
  logger.wandb.offline:
    value: false
command:
  - ${env}
  - python
  - -m
  - src.train
  - ${args_no_hyphens}
