# Image correction: src.correction.correct_image vs the reference rectification (splat-inverted
# flow, column-wise interpolation of the holes, cv2.remap), on the ground-truth flows of simulated
# test frames; PSNR / SSIM against GS1.   python -m src.bench target=rectify [target.device=cuda]
defaults:
  # the simulated test data (recorded + processed into paths.data_dir when absent)
  - /data@data: sim_tumrs
  - _self_

name: rectify

data:
  root: ${paths.data_dir}/sim_tumrs/processed_320x256
  sim:
    seqs: [2]
  prepare:
    resolution: [320, 256]
    seqs: [2]
  test_seqs: [2]
  num_workers: 0

# score against the simulator's true GS1 render (else the processed images_gs, made by ours)
true_gs1: true
# border (px) left out of the *_inner scores (image edges lack information for every method)
margin: 8
# test sequences (null = data.test_seqs) and frames taken from each (evenly spaced)
seqs: null
frames_per_seq: 32
# torch device of ours (the reference is numpy + OpenCV on the CPU)
device: cpu
# frames per correct_image call, and its fixed-point iterations (4: its default, as used by
# src.prepare and src.eval: 99 % of the nodes within 0.004 px of the converged inverse; PSNR is
# the same to 0.005 dB from 2 iterations on)
batch_size: 8
iters: 4
# CPU threads of torch (ours) and OpenCV (the reference), null = their defaults. One thread: on
# the shared 2-core machine two threads made ours up to 18x slower (oversubscription)
threads: 1
# timed passes over the frames (the three methods take turns in each); the fastest counts
repeats: 5
# pass criterion: ours >= min_speedup x the reference's frames/s (and PSNR, SSIM >= reference's);
# 10: the target of issue 11
min_speedup: 10.0
