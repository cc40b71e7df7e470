# @package _global_
# overfit a handful of batches: the loss must go to ~0 if the model and the loss are right
defaults:
  - default

trainer:
  max_epochs: 20
  overfit_batches: 3
