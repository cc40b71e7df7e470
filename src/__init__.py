"""IMU-assisted single-view rolling-shutter correction."""
