# The layout of this folder for src.correct and src.calibrate (docs/formats.md, "The description
# file"): python -m src.correct input=samples/phone-cc9pro-car method=gyro out_dir=<dir>
frames: frames/RE_frame-{n}.jpg
frame_times: {file: framestamp.txt, unit: s, row: number, stamp: first}
gyro: {file: gyro.txt, columns: [0, 1, 2], time_column: 3, unit: rad/s, time_unit: s}
# the publishers' K_cc9_600_800 (gyro_readings_to_H.py); its skew -0.6974 px is dropped (the
# camera model has none); no distortion published
camera: {intrinsics: [573.8534, 575.0448, 406.0101, 309.0112], distortion_model: none}
# the signed axis permutation nearest to the rotation python -m src.calibrate estimated with
# T_cam_imu: estimate (11.1 degrees from it; camera x = -gyro y, y = -gyro x, z = -gyro z)
T_cam_imu: yxz
# measured, not stated by the publishers: python -m src.calibrate input=samples/phone-cc9pro-car
# with T_cam_imu yxz and readout_s: estimate gave 31.641 +- 0.839 ms (top to bottom) and an
# offset of -2.649 +- 0.491 ms (samples/README.md); put `estimate` back to re-measure them
readout_s: 0.031641
timeshift_cam_imu: -0.002649
