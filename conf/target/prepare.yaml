# `python -m src.bench target=prepare`: dataset generation speed and memory (src.data.prepare) on
# simulated sequences processed to 320x256, and the image correction (src.correction) against the
# reference approach, scored against the rendered GS1 truth.
name: prepare
# simulated recordings (made once, kept) and scratch output (deleted after the run)
raw_dir: ${paths.data_dir}/bench_prepare/raw
out_dir: ${paths.data_dir}/bench_prepare/out
raw_resolution: [640, 512]
seed: 0
record_workers: 2
# two sequence lengths (frames): peak memory must not grow with the length
lengths: [8, 24]
# pipeline threads: torch (geometry) and OpenCV (flow) per stage; the two stages run in parallel,
# so 1 + 1 uses the 2 cores. The geometry steps alone are timed with 1 and `threads` threads.
torch_threads: 1
cv2_threads: 1
threads: 2
# frames of the geometry-step timing and of the correction comparison; timed repetitions
geometry_frames: 8
# frames of the per-pixel (authors'-style) baseline of the geometry steps, timed in the same run
authors_frames: 2
correction_frames: 8
correction_batch: 8
repeats: 3
