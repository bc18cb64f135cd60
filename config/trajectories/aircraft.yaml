# The designed aircraft trajectory (scripts/make_trajectories.py): 10 min at 10 Hz, weaving and
# climbing; interpolated to a 200 Hz IMU by exact inverse mechanization.
name: aircraft-trajectory
imu: {rate_hz: 200}
trajectory: {file: aircraft.csv, format: csv}
