initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 100, gyro: {bias_gm_sigma_deg_h: 1, bias_correlation_time_s: 1.0e15}}
motion:
  - [1, 20, 0, 0]
