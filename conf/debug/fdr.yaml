# @package _global_
# fast_dev_run: one batch of train, val and test, to catch errors quickly
defaults:
  - default

trainer:
  fast_dev_run: true
