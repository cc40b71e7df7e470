# Weights & Biases. Offline by default (no account or internet needed): runs land in
# <run folder>/wandb/ and upload later with `wandb sync <run folder>/wandb/offline-run-*`.
# With an account: logger.wandb.offline=false (after `wandb login`).
wandb:
  _target_: lightning.pytorch.loggers.wandb.WandbLogger
  name: null # run name; null lets wandb pick one
  save_dir: ${paths.output_dir}
  offline: true
  id: null # pass the id of a crashed run to continue that same run
  anonymous: null
  project: imu-rs-correction
  log_model: false
  prefix: ""
  group: ""
  tags: ${tags}
  job_type: ${task_name}
