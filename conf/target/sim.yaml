# `python -m src.bench target=sim`: recording speed of the simulator (frames per second, both
# cameras, PNG writing included) at each raw resolution, and the input EPE of each motion preset.
name: sim
# raw resolutions [W, H] to time, and frames recorded at each (after one warm-up frame)
resolutions: [[640, 512], [1280, 1024]]
frames: 4
preset: handheld
seed: 0
threads: 1
# input EPE (mean |RS -> GS1 flow| at 320x256-equivalent scale) per preset
epe_presets: [handheld, rotation, translation, slow, fast]
epe_frames: 20
epe_stride: 8
