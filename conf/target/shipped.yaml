# `python -m src.bench target=shipped`: the shipped networks (src/models/shipped.py) made and
# measured (src/benchmarks/shipped.py). Trains the depth network and the two pose networks on
# the simulated rigs of conf/data/sim_rigs.yaml (python -m src.train experiment=shipped_depth |
# shipped_pose), writes their slim checkpoints and shipped.json into weights_dir, then corrects
# simulated recordings of held-out rigs (cameras, readouts, IMU rates none of the training rigs
# has) with `python -m src.correct method=network score=true` and no model option (the shipped
# weights) against method=gyro on the same recording, times both at 640 x 512, and writes out_md
# (+ .csv) and the model card.
name: shipped

out_md: ${paths.root_dir}/docs/results/shipped.md
model_card: ${paths.root_dir}/docs/model-card.md
weights_dir: ${paths.root_dir}/src/models/weights
# training runs, recordings and corrections (the runs are kept: a rerun with train=false reuses
# them)
work_dir: ${paths.data_dir}/shipped
train: true
seed: 1
# extra src.train options of every training job (e.g. [trainer.max_epochs=2] for a quick try)
train_args: []
jobs:
  depth: [experiment=shipped_depth]
  pose: [experiment=shipped_pose]
  pose_causal: [experiment=shipped_pose, model.net.future_s=0.0, "tags=[shipped,pose,causal]"]
# frames of each held-out recording
frames: 40
# name: [src.simulate options]: rigs away from the training draws' centre
held_out:
  r512x384_btt_150hz: ["raw_resolution=[512,384]", fov_deg=90, readout_s=0.022, readout_direction=bottom_to_top, imu.rate_hz=150, format=euroc, seed=101]
  r640x360_wide: ["raw_resolution=[640,360]", fov_deg=110, readout_s=0.030, imu.rate_hz=400, seed=102]
  r320x320_fast: ["raw_resolution=[320,320]", fov_deg=75, readout_s=0.012, imu.rate_hz=1000, preset=fast, seed=103]
  r480x270_radtan: ["raw_resolution=[480,270]", fov_deg=85, distortion_model=radtan, "distortion=[-0.25,0.06,0.001,-0.001]", readout_s=0.018, preset=slow, format=euroc, seed=104]
  tum_640x512: ["raw_resolution=[640,512]", seed=105]
  r400x300_btt_pan: ["raw_resolution=[400,300]", fov_deg=100, readout_s=0.035, readout_direction=bottom_to_top, imu.rate_hz=120, preset=pan, format=euroc, seed=106]
# the held-out rigs to run (names of held_out; null = all)
rigs: null
# the speed runs: a recording of this many frames at 640 x 512 (the TUM rig), corrected without
# scoring by method=gyro and method=network (shipped), frames/s end to end
speed_frames: 60
speed_size: [640, 512]
# pairs of speed runs (gyro, then network), each pair's ratio measured back to back: the medians
# are reported (one pair is at the mercy of the other processes on a shared machine)
speed_repeats: 3
goals:
  # EPE of method=network (shipped) over method=gyro's, on every held-out recording
  offline_ratio: 0.75
  causal_ratio: 0.9
  # frames/s end to end at speed_size
  fps: 30
