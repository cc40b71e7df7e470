# `python -m src.bench target=correct`: end-to-end frames/s of `python -m src.correct` (read,
# undistort, row IMU, networks, projection, correction, PNG write), per stage, at the paper's size
# with ResNet-34 RsPoseNet + RsDepthNet (random weights: speed does not depend on them), in
# PyTorch and with the ONNX exports (onnxruntime), and for method=gyro; baseline in the same run:
# the two networks alone on in-memory batches.
#   python -m src.bench target=correct [target.device=cuda target.autocast=bf16]
name: correct

# the simulated EuRoC recording the runs correct (recorded when absent)
raw_dir: ${paths.data_dir}/bench_correct
sim:
  frames: 24
  seed: 3
  preset: handheld
  raw_resolution: [640, 512]
# network input / output camera (W, H) and the networks
size: [320, 256]
backbone: resnet34
# torch / onnxruntime CPU threads of the network runs (the issue's measurement: 2). On a busy
# shared 2-core machine one thread is far faster (measured there: gyro 89.6 frames/s with 1
# thread, 3.1 with 2)
threads: 2
# torch threads of the gyro run: 1, what src.correct uses for method=gyro unless threads is set
# (its tensor work is small; reading and PNG writing run in their own threads). Measured on the
# idle 2-core machine: 137 frames/s with 1, 87-93 with 2
gyro_threads: 1
batch_size: 4
# torch | onnx | gyro runs, in this order
runs: [torch, onnx, gyro]
# frames of the untimed warm-up run before each timed run
warmup_frames: 4
# the networks alone: batch size and timed batches (after one warm-up batch)
alone_batch: 8
alone_batches: 2
# torch device (cuda: the networks, projection and correction on the GPU) and autocast (bf16)
device: cpu
autocast: null
# goals of the issue (end-to-end frames/s)
goals: {torch: 5.0, onnx: 10.0, gyro: 100.0}
