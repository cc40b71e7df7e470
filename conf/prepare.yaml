# @package _global_
# Entry config of `python -m src.prepare raw_dir=... out_dir=... resolution=[W,H]` (paper §3.1):
# raw TUM-RS sequences (real download or `python -m src.simulate`) -> the processed training set
# (docs/formats.md). Resumable: a rerun skips finished frames.

defaults:
  # the processing options with their defaults, from src.data.prepare.PrepareOptions, and
  # resolution from src.data.prepare.RESOLUTION (stored in Hydra's ConfigStore by src/prepare.py:
  # one home for each default)
  - prepare_options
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
# the output size: resolution=[W,H] (multiples of 32; default src.data.prepare.RESOLUTION, the
# paper's, composed in with `prepare_options`)
# sequence numbers to process, e.g. [1, 2]; null = every dataset-seq* found
seqs: null
# compare the output with the simulator's exact truth (simulated sequences only) and write
# verify_report.md / verify_report.json into out_dir
verify: false
# frames per sequence that also get PSNR/SSIM of images_gs against a rendered GS1 (slow part)
verify_image_frames: 2
# show progress bars and the closing summary
progress: true

# --- processing options ---
# Every field of src.data.prepare.PrepareOptions (src/data/prepare/pipeline.py: defaults and
# meanings there, composed in as `prepare_options`) is a key of this config, e.g.
# consistency_px=2.0 min_parallax_deg=0.2 mocap_smoothing=gcv max_frames=20 row_delay_s=3e-5
