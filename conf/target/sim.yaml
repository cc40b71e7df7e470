# `python -m src.bench target=sim`: recording speed of the simulator (frames per second, both
# cameras rendered and written as PNG) at each raw resolution, and the input EPE of each preset.
name: sim
# raw resolutions [W, H] to time, and frames recorded at each (after a 1-frame warm-up run)
resolutions: [[640, 512], [1280, 1024]]
frames: 4
preset: handheld
seed: 0
# torch threads per process; also timed with this many worker processes (1 = skip)
threads: 1
workers: 2
# input EPE (mean |RS -> GS1 flow| at 320x256 scale) per preset: frames and sequences averaged,
# grid step in 320x256 pixels
epe_presets: [handheld, rotation, translation, slow, fast]
epe_frames: 40
epe_seqs: 4
epe_stride: 8
