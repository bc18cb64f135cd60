"""Sensor error models: the IMU (noise, bias, scale factor, ...) and the GNSS receiver."""
