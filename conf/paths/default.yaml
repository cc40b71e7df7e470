# Where things live. PROJECT_ROOT is set by the entry points to the repository root, so runs
# started from any working directory write to the same places.
root_dir: ${oc.env:PROJECT_ROOT,.}

# datasets: simulated raw recordings and processed training sets (git-ignored)
data_dir: ${paths.root_dir}/data

# every run's folder lives below this (git-ignored)
log_dir: ${paths.root_dir}/logs

# this run's folder, made by Hydra (checkpoints, metrics.json, logs, config)
output_dir: ${hydra:runtime.output_dir}

# the folder the command was started from
work_dir: ${hydra:runtime.cwd}
