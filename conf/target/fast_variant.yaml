# `python -m src.bench target=fast_variant`: the fast network variant's EPE in the simulated
# Table 2 setting, as trained (PyTorch), exported (ONNX, graph-optimised) and int8-quantised,
# beside the gyro-prior RsPoseNet; writes docs/results/fast_variant.md (and fast_variant.json)
# (src/benchmarks/fast_variant.py). The runs are training run folders, one per seed:
#   python -m src.train experiment=sim_table2_fast seed=1           (and seed=2)
#   python -m src.train experiment=sim_table2_fast_depth seed=1
#   python -m src.train experiment=sim_table2_gyro_prior seed=1     (and seed=2)
name: fast_variant

fast_runs: null
depth_run: null
gyro_prior_runs: null
# more Table 2 pose runs to list beside them: {label: [run, ...]}
other_runs: null
# the processed Table 2 data the runs were trained and tested on
data_root: ${paths.data_dir}/sim_table2/processed_160x128
test_seqs: [2, 7]
batch_size: 8
# calibration frames of the int8 quantisation (from the training sequences' validation frames)
calibration_frames: 32
# torch / onnxruntime threads
threads: 2
# a bench.json of `python -m src.bench target=correct` whose end-to-end frames/s are quoted
speed: null
# the goal: EPE within this fraction of the gyro-prior RsPoseNet's on every test sequence
goal_ratio: 0.10
out: ${paths.root_dir}/docs/results
# image size (W, H) of the operation counts (the paper's network size)
flops_size: [320, 256]
