initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 100, mounting_deg: [0, 0, 1000]}
motion:
  - [1, 20, 0, 0]
