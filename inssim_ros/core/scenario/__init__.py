"""The input: scenario files, their fields and plausibility limits, the motion segments and the profile table
they build, the IMU and GNSS blocks, trajectory files and GPS time."""
