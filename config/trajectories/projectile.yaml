# The designed projectile trajectory (scripts/make_trajectories.py): 10 s at 100 Hz, 100 m/s at
# 30 deg elevation; IMU at 1 kHz by exact inverse mechanization.
name: projectile-trajectory
imu: {rate_hz: 1000}
trajectory: {file: projectile.csv, format: csv}
