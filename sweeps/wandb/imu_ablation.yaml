# W&B sweep of the paper's IMU ablation (for users with an account):
#   wandb sweep sweeps/wandb/imu_ablation.yaml   then   wandb agent <entity>/<project>/<sweep id>
# Each agent run is `python -m src.train <overrides>`; the dashboard groups them by model.sensors.
program: src/train.py
project: imu-rs-correction
method: grid
metric:
  name: val/epe
  goal: minimize
parameters:
  experiment:
    values: [paper_ablation_none, paper_ablation_acc, paper_ablation_gyr, paper_rsposenet]
  logger.wandb.offline:
    value: false
command:
  - ${env}
  - python
  - -m
  - src.train
  - ${args_no_hyphens}
