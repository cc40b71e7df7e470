# `python -m src.bench target=replay`: real motion replayed with exact truth
# (src/benchmarks/replay.py): per source a simulated recording whose rotation is its recorded
# gyroscope, calibrated by src.calibrate and corrected by src.correct method=gyro with the true,
# the stated and the estimated timing; writes out_md (+ .csv).
name: replay

out_md: ${paths.root_dir}/docs/results/replay.md
# simulated recordings, calibrations and corrections (replaced on every run)
work_dir: ${paths.data_dir}/replay
# the photographs the rooms are textured with (the phone clip's frames)
photos: ${paths.root_dir}/samples/phone-cc9pro-car/frames
# name: {gyro_log: <any recording the input layer opens, a video or a .gcsv>, note: <text>,
#        simulate_args: [<extra options of src.simulate, e.g. motion.gyro_log_speed=5>]}
sources:
  karma:
    gyro_log: ${paths.root_dir}/samples/karma.mp4
    note: "A gimbal drone (GoPro HERO5 Black on a Karma grip): slow, smooth rotation."
  phone:
    gyro_log: ${paths.root_dir}/samples/phone-cc9pro-car
    note: "A handheld phone filming from a car (Xiaomi Mi CC9 Pro, 412 Hz raw gyroscope)."
  handheld:
    gyro_log: ${paths.root_dir}/samples/phone-cc9pro-car
    simulate_args: [motion.gyro_log_speed=5]
    note: "A stand-in for a fast handheld trace (none ships here): the phone's hand replayed 5 times faster (median rate 0.1 -> 0.5 rad/s, 99th percentile 0.58 -> 2.9 rad/s; motion.gyro_log_speed=5). Replace it with a real one: target.sources.handheld.gyro_log=<file> target.sources.handheld.simulate_args=[]."
# the goals of issue 26 are checked on this source (a fast handheld trace)
goal_source: handheld
goals:
  offset_ms: 0.5
  readout_rel: 0.03
  epe_ratio: 0.25
sim:
  frames: 60
  fps: 30
  raw_resolution: [320, 256]
  readout_s: 0.016
  seed: 0
  preset: handheld
  imu: {time_offset_s: 0.012}
  # overrides of the preset's translation statistics, e.g. {trans_speed_rms: 0}
  motion: {}
# extra options of src.calibrate
calibrate_args: []
