# Run and sweep folders: logs/<task>/runs/<time> and logs/<task>/multiruns/<time>/<job number>.
run:
  dir: ${paths.log_dir}/${task_name}/runs/${now:%Y-%m-%d}_${now:%H-%M-%S}
sweep:
  dir: ${paths.log_dir}/${task_name}/multiruns/${now:%Y-%m-%d}_${now:%H-%M-%S}
  subdir: ${hydra.job.num}

job:
  chdir: false

job_logging:
  handlers:
    file:
      # the log file of a run sits in its own folder
      filename: ${hydra.runtime.output_dir}/${task_name}.log
