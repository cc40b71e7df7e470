# Run and sweep folders: logs/<task>/runs/<time> and logs/<task>/multiruns/<time>/<job>, the job
# folder named by its number and the overrides that differ between the jobs, e.g.
# 0_model.sensors-none (src/utils/cli.py leaves the fixed overrides out of override_dirname; no
# `=` or `,` in the name, so that a path into it is a valid override value: pose_ckpt=<path>).
run:
  dir: ${paths.log_dir}/${task_name}/runs/${now:%Y-%m-%d}_${now:%H-%M-%S}
sweep:
  dir: ${paths.log_dir}/${task_name}/multiruns/${now:%Y-%m-%d}_${now:%H-%M-%S}
  subdir: ${job_subdir:${hydra.job.num},${hydra.job.override_dirname}}

job:
  chdir: false
  config:
    override_dirname:
      kv_sep: "-"
      item_sep: "+"

# Optuna's SQLite storage (alembic) would log each of its plugins at INFO
hydra_logging:
  loggers:
    alembic:
      level: WARNING

job_logging:
  handlers:
    file:
      # the log file of a run sits in its own folder
      filename: ${hydra.runtime.output_dir}/${task_name}.log

# --help lists the groups this app uses (src/utils/app_help.py), not every group under conf/
help:
  template: |
    ${hydra.help.header}
    == Configuration groups ==
    Compose your configuration from those groups (group=option)

    ${app_config_groups:}

    == Config ==
    Override anything in the config (foo.bar=value)

    $CONFIG

    ${hydra.help.footer}
