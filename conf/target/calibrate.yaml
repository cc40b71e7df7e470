# `python -m src.bench target=calibrate`: seconds of `python -m src.calibrate` per stage (read,
# track, coarse, row_delay, refine, uncertainty, windows) on a simulated 640 x 512 EuRoC
# recording, the timing=check estimate of src.correct (check_windows x check_frames frames), and
# as the baseline measured in the same run the gyro correction of the same recording
# (src.correct method=gyro).
name: calibrate

# the simulated recording (recorded when absent)
raw_dir: ${paths.data_dir}/bench_calibrate
sim:
  frames: 60
  seed: 5
  preset: handheld
  raw_resolution: [640, 512]
  readout_s: 0.02
  imu: {time_offset_s: 0.017, time_offset_known: false}
# torch threads (src.calibrate's default)
threads: 1
# the check of src.correct timing=check
check_windows: 3
check_frames: 10
# frames of the method=network run (random-weight ResNet-34 networks at 320 x 256, 1 thread)
network_frames: 8
# goal of the issue: seconds for 60 frames at 640 x 512 on the 2-core machine
goal_s: 60.0
# a recording of your own, measured instead of the real clips below (python -m src.bench
# target=calibrate input=<recording> lens=<profile>: src/bench.py sets input, and open to the
# input keys given; its goal: goal_s)
input: null
# real clips (name: {input, open: reader options, goal_s}): the whole calibration and
# method=gyro of the same frames, in the same run
real:
  karma:
    input: ${paths.root_dir}/samples/karma.mp4
    open:
      lens: ${paths.root_dir}/samples/gyroflow-lens-GoPro_HERO5_Black_Wide_NO-EIS_16by9.json
    goal_s: 60.0
  phone:
    input: ${paths.root_dir}/samples/phone-cc9pro-car
    open: {}
    goal_s: 30.0
# write calibrate_bench.md / .json here (e.g. ${paths.root_dir}/docs/results; null: bench.json
# only)
results_dir: null
