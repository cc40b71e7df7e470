# wandb (offline) and a plain CSV side by side
defaults:
  - csv
  - wandb
