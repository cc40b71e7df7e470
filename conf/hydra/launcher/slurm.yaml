# @package hydra.launcher
# SLURM through submitit (hydra-submitit-launcher), one task per GPU as Lightning's DDP expects
# (it refuses to start when --ntasks-per-node differs from trainer.devices): tasks and GPUs per
# node follow trainer.devices, nodes follow trainer.num_nodes.
#   python -m src.train --multirun hydra/launcher=slurm hydra.launcher.partition=<p> \
#     trainer=ddp trainer.devices=4 sweep=imu_ablation data.root=<processed folder>
# Any field of submitit_slurm can still be set: hydra.launcher.timeout_min=600, ...
defaults:
  - submitit_slurm

tasks_per_node: ${trainer.devices}
gpus_per_node: ${trainer.devices}
nodes: ${oc.select:trainer.num_nodes,1}
