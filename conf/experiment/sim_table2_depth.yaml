# @package _global_
# Simulated Table 2, the oracle row: RsDepthNet (the paper's DispNet-style network, masked L1,
# Adam 1e-3) trained on the same data; its test logs the oracle, the ground-truth row poses
# projected with the predicted depth (what the depth errors alone cost the full pipeline).
# DispNet runs at ~2.6 samples/s on one core here: 3 epochs (~6 minutes) keep the sweep in budget.
defaults:
  - sim_table2_base
  - override /model: rsdepthnet

tags: ["sim_table2", "rsdepthnet"]

optimized_metric: val/loss

trainer:
  max_epochs: 3
