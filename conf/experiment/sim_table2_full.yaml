# @package _global_
# Simulated Table 2, "Full": RsPoseNet with the gyroscope and the accelerometer. The other IMU
# settings (sim_table2_none/_acc/_gyr) and the gyro prior (sim_table2_gyro_prior) change only
# what they name. Schedule as the paper's two phases, shortened: pose loss 6 epochs at 1e-3, then
# EPE 4 epochs at 1e-4 from the best phase-1 weights; LSTMs started small with a high forget bias
# (as the quick start: a short run needs a well-conditioned start).
defaults:
  - sim_table2_base
  - override /model: rsposenet

tags: ["sim_table2", "rsposenet", "full"]

model:
  sensors: full
  backbone: resnet18
  backbone_weights: null
  net:
    lstm_forget_bias: 5.0
    lstm_init_scale: 0.03
  phases:
    - {loss: pose, epochs: 6, lr: 1.0e-3}
    - {loss: epe, epochs: 4, lr: 1.0e-4}
