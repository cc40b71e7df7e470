# Distributed data parallel on several GPUs (and nodes: trainer.num_nodes=N).
defaults:
  - default

strategy: ddp
accelerator: gpu
devices: 4
num_nodes: 1
sync_batchnorm: true
