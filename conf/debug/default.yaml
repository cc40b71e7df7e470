# @package _global_
# Base of every debug preset: one CPU process, no loggers or callbacks, verbose logs.

task_name: debug

callbacks: null
logger: null

extras:
  ignore_warnings: false

hydra:
  job_logging:
    root:
      level: DEBUG

trainer:
  max_epochs: 1
  accelerator: cpu
  devices: 1
  detect_anomaly: true

data:
  num_workers: 0
  pin_memory: false
