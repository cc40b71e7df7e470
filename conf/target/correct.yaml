# `python -m src.bench target=correct`: frames/s of every correction method in one run
# (src/benchmarks/correct.py): the paper's networks (PyTorch, ONNX) and the fast variant (PyTorch,
# ONNX int8) end to end at the network size, with the networks alone as baselines; method=gyro
# in and out at 640 x 512 and 1920 x 1080: the correction alone, MP4 -> MP4 end to end against
# decode + encode alone, the forward path it replaced, and src.correct's PNG pipeline. The load
# average is recorded with every run (retake it on an idle machine for idle numbers).
#   python -m src.bench target=correct [target.runs=[gyro]] [target.device=cuda target.autocast=bf16]
name: correct

# the simulated EuRoC recording the runs correct (recorded when absent)
raw_dir: ${paths.data_dir}/bench_correct
sim:
  frames: 24
  seed: 3
  preset: handheld
  raw_resolution: [640, 512]
# network input / output camera (W, H) and the paper's pose backbone
size: [320, 256]
backbone: resnet34
# torch / onnxruntime CPU threads of the network runs (the issue's measurement: 2)
threads: 2
# torch threads of the gyro runs: 1, what src.correct uses for method=gyro unless threads is set
gyro_threads: 1
batch_size: 4
# the network runs again at these thread counts (torch and onnxruntime), keys `<run>_threads<N>`:
# on a shared machine one thread can beat two (the issue's measurement)
thread_variants: [1]
# torch | onnx | onnx_int8 | fast_torch | fast_onnx | gyro runs, in this order (gyro: every
# gyro_sizes entry; onnx_int8: the paper's networks with their convolutions quantised to int8,
# calibrated on calibration_frames of the recording, graph-optimised, and their EPE against the
# float ONNX networks' on accuracy_frames frames, onnx_int8_accuracy);
# also imu_window | imu_window_fast (the IMU-window model with RsDepthNet / FastDepthNet) and
# network_size_gyro (method=gyro at `size` through the network runs' call: their baseline), e.g.
# target.runs=[imu_window,imu_window_fast,network_size_gyro]
runs: [torch, onnx, onnx_int8, fast_torch, fast_onnx, gyro]
# the fast variant's ONNX files: convolutions quantised to int8 (calibrated on this many of the
# recording's frames), then onnxruntime's graph optimisation
fast_int8: true
calibration_frames: 8
# onnx_int8: frames scored (untimed) by the float and the int8 paper networks, and the tolerance
# of the int8 EPE over the float's (goal: int8 EPE <= (1 + tolerance) x float EPE)
accuracy_frames: 8
# onnx_int8: the float and the int8 ONNX networks alone, back to back this many times (alone_batch
# images, alone_batches timed batches each): medians and each pair's ratio (onnx_int8_alone)
alone_repeats: 3
int8_epe_tolerance: 0.05
# frames of the untimed warm-up run before each timed network / PNG run
warmup_frames: 4
# the networks alone: batch size and timed batches (after one warm-up batch)
alone_batch: 8
alone_batches: 2
# torch device (cuda: the networks, projection and correction on the GPU) and autocast (bf16)
device: cpu
autocast: null

# method=gyro, in and out at each size: the raw_dir recording's size, and hd_size: the central
# rows of hd_sim (the simulated rig has a 5:4 sensor), recorded into hd_dir when absent
gyro_sizes: [[640, 512], [1920, 1080]]
hd_dir: ${paths.data_dir}/bench_correct_hd
hd_sim:
  frames: 36
  seed: 3
  preset: handheld
  raw_resolution: [1920, 1536]
hd_size: [1920, 1080]
# the recording's frames are corrected this many times over (more frames per timing)
passes: 5
# frames of the forward path (the one method=gyro used before the inverse mapping)
forward_frames: 8
# also time `python -m src.correct` itself, MP4 + .gcsv in, export=video out, per gyro size
# (with the PNG frames, and again frames=false: the MP4 alone), its plausibility check included
src_correct_video: true
# time to src.correct's error line on a missing input and to --help, against importing torch
startup: true
startup_repeats: 3
# and on the raw_dir recording's settings recorded as these bag kinds, export=rosbag out (the
# bag reading and writing stages; recorded into <raw_dir>_<kind> when absent)
file_runs: [rosbag1, rosbag2, mcap]
# MP4 encoding of the end-to-end runs (PyAV, libx264, yuv420p); threads 0 = the codec's choice
video: {codec: libx264, preset: ultrafast, crf: 18, threads: 0}

# goals of the issue (frames/s): networks end to end; gyro per measurement
goals:
  torch: 5.0
  onnx: 10.0
  onnx_int8: 10.0
  fast_onnx: 30.0
  gyro_640x512: {total: 200.0}
  gyro_1920x1080: {correction: 60.0, total: 30.0}
# write realtime.md / realtime.json (every measurement with its goal, the load, command, commit,
# machine) into this folder, e.g. ${paths.root_dir}/docs/results (null: bench.json only), as
# <results_name>.md / .json (a run of some of the runs into its own file, e.g. realtime_int8)
results_dir: null
results_name: realtime
