initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 1.0e308}
imu: {rate_hz: 50, grade: stim300}
gnss: {rate_hz: 1, outage_pattern: {period_s: 10, duration_s: 5}}
motion:
  - [1, 20, 0, 0]
