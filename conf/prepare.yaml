# @package _global_
# Entry config of `python -m src.prepare raw_dir=... out_dir=... resolution=[W,H]` (paper §3.1):
# raw TUM-RS sequences (real download or `python -m src.simulate`) -> the processed training set
# (specs/processed-format.md). Resumable: a rerun skips finished frames.

defaults:
  - _self_
  - flow: dis # optical flow GS0 <-> RS: dis (OpenCV, default) or raft (needs flow.weights=<file>)
  - paths: default
  - extras: default
  - hydra: default
  - optional local: default

task_name: prepare

# folder with dataset-seq<N>/dso/... ; the processed set is written to out_dir/seq<NN>/cam1/...
raw_dir: ${paths.data_dir}/sim_raw
out_dir: ${paths.data_dir}/sim_processed
# output size [W, H]
resolution: [320, 256]
# sequence numbers to process, e.g. [1, 2]; null = every dataset-seq* found
seqs: null
# compare the output with the simulator's exact truth (simulated sequences only) and write
# verify_report.md / verify_report.json into out_dir
verify: false
# frames per sequence that also get PSNR/SSIM of images_gs against a rendered GS1 (slow part)
verify_image_frames: 2
# show progress bars and the closing summary
progress: true

# --- processing options (src.data.prepare.PrepareOptions) ---
# forward-backward flow consistency threshold (px)
consistency_px: 1.0
# triangulation: smallest accepted angle between the RS and GS0 rays (deg); below -> NaN depth
min_parallax_deg: 0.1
# cv2.fisheye.stereoRectify: 0 = only valid pixels, 1 = whole raw view; fov_scale > 1 zooms out
balance: 0.0
fov_scale: 1.0
# a frame whose readout overlaps a longer gap between mocap / IMU samples is dropped (s)
max_mocap_gap_s: 0.05
max_imu_gap_s: 0.05
# raw row delay override (s); null = the reader's (readout 30.18 ms / raw rows)
row_delay_s: null
# process only the first N kept frames of each sequence (null = all)
max_frames: null
# denoising of the mocap samples before the row-pose splines (cubic smoothing splines): a float
# lam (3e-5: chosen on simulated handheld sequences), gcv (lam by generalised cross-validation,
# adapts to the noise, ~60x slower), or null (interpolate the raw samples like the paper's
# scripts; mocap noise then dominates the row poses: 0.64 px GS1-flow error instead of 0.08)
mocap_smoothing: 3.0e-5
# threads of torch (geometry) and OpenCV (rectification, DIS) during the run; the next frame's
# flow already runs beside this frame's geometry, so 1 + 1 fills two cores (null = as is)
torch_threads: 1
cv2_threads: 1
# fixed-point iterations of the flow inversion for the GS1 image
correction_iters: 4
