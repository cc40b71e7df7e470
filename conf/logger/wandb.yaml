# Weights & Biases. Offline by default (no account or internet needed): runs land in
# <run folder>/wandb/ and upload later with `wandb sync <run folder>/wandb/offline-run-*`.
# With an account: logger.wandb.offline=false (after `wandb login`).
# Every job of a multirun is its own run, grouped by experiment and tagged by sensors, model and
# data, so the dashboard's ablation view is "group by model.sensors" (or by tag).
wandb:
  _target_: lightning.pytorch.loggers.wandb.WandbLogger
  _convert_: all # plain lists and dicts for wandb (the tags below are a config list)
  name: null # run name; null lets wandb pick one
  save_dir: ${paths.output_dir}
  offline: true
  # continue a crashed run: logger.wandb.id=<its id> ckpt_path=<its last.ckpt>
  id: null
  resume: allow
  project: imu-rs-correction
  log_model: false
  prefix: ""
  group: ${hydra:runtime.choices.experiment}
  tags: ${concat:${tags},['sensors=${oc.select:model.sensors,none}','model=${hydra:runtime.choices.model}','data=${hydra:runtime.choices.data}']}
  job_type: ${task_name}
