# Static: 10 minutes at rest, level, facing north. The IMU sees only the Earth
# rate and normal gravity; the truth does not move.
name: static
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 200}
motion:
  - [1, 600, 0, 0]
