# `python -m src.bench target=real_clips`: the calibration and the three no-truth quality metrics
# of real recordings (src/benchmarks/real_clips.py); writes out_md (+ .csv, _calibration.csv and
# the figure _frame.png beside it). A recording that cannot be opened fails the command, named.
name: real_clips

out_md: ${paths.root_dir}/docs/results/real_clips.md
# calibrations and corrections (replaced on every run)
work_dir: ${paths.data_dir}/real_clips
# name: {input: <recording>, args: [<options of src.calibrate / src.correct>], cannot_show: <text>,
#        rotation_args: [<options of one more src.calibrate run that estimates the IMU rotation,
#        e.g. T_cam_imu=estimate for a recording that states it>]}
recordings:
  karma:
    input: ${paths.root_dir}/samples/karma.mp4
    args: ["lens=${paths.root_dir}/samples/gyroflow-lens-GoPro_HERO5_Black_Wide_NO-EIS_16by9.json"]
    cannot_show: "a gimbal holds the camera nearly still, so there is almost no rolling shutter to remove and every metric is expected within noise."
  phone:
    input: ${paths.root_dir}/samples/phone-cc9pro-car
    args: []
    rotation_args: [T_cam_imu=estimate]
    cannot_show: "without ground truth it cannot give the EPE or PSNR of the correction; a rotation-only correction leaves the car's translation (near parallax) uncorrected."
# src.calibrate windows (s) and extra options
window_s: 1.0
calibrate_args: []
# the goals of issue 26 are checked on this recording
goal_recording: phone
figure:
  recording: phone
  frame: 50
