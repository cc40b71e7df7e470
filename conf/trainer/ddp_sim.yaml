# Two CPU processes talking over gloo: exercises the DDP code paths without a GPU (tests, CI).
defaults:
  - default

strategy: ddp_spawn
accelerator: cpu
devices: 2
