# S: a right half-circle followed by a left half-circle at 10 m/s.
name: S
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 200}
motion:
  - [1, 30, 0, 0]
  - [3, 20, 10, 0]
  - [1, 10, 0, 0]
  - [7, 30, 0, 180]    # right, 180 deg in 30 s
  - [7, 30, 0, -180]   # left, 180 deg in 30 s
  - [1, 10, 0, 0]
  - [3, 20, 0, 0]
  - [1, 10, 0, 0]
