"""Calibration of a recording from its own images and gyroscope (``python -m src.calibrate``):
the camera-IMU time offset, the rolling-shutter row delay and readout direction, the gyro bias
and the IMU-to-camera rotation (``estimate``), and the quality of a correction without ground
truth on the same tracked features (``quality``). ``docs/calibration.md`` describes the method.
"""
