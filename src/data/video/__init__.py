"""Videos read as recordings to correct: frames decoded by PyAV (``frames``), the gyro and camera
facts of telemetry-parser (``telemetry``), the reader (``recording``)."""
