# `python -m src.bench target=threads`: the CPU thread defaults of `python -m src.correct`
# (src.inference.run.default_threads) against every thread count, for PyTorch, ONNX
# (onnxruntime) and method=gyro, on an idle machine and under load (busy-loop processes started
# by the bench, one per core by default); end-to-end frames/s of the real stream, all measured
# in one run (src/benchmarks/threads.py).
#   python -m src.bench target=threads [target.conditions=[idle]] [target.threads=[1,2,4,8]]
name: threads

# the simulated EuRoC recording the runs correct (recorded when absent)
raw_dir: ${paths.data_dir}/bench_threads
sim:
  frames: 12
  seed: 3
  preset: handheld
  raw_resolution: [640, 512]
# network input / output camera (W, H) and the pose network's backbone (the paper's: resnet34)
size: [320, 256]
backbone: resnet34
# thread counts to measure (null = 1, one core less than the machine, all its cores); the
# default src.correct picks is measured too
threads: null
batch_size: 4
# torch | onnx | gyro runs, in this order
runs: [torch, onnx, gyro]
# idle (nothing started) | load (load_procs busy loops, null = one per core), in this order
conditions: [idle, load]
load_procs: null
# seconds the busy loops run before the first timed run of the load condition
settle_s: 2.0
# frames of the untimed warm-up run before each timed run
warmup_frames: 2
# the default is "ok" where its frames/s are within this share of the best count's
tolerance: 0.1
# write threads.md / threads.json (every count, the default's standing, the load, command,
# commit, machine) into this folder, e.g. ${paths.root_dir}/docs/results (null: bench.json only)
results_dir: null
