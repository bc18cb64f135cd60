initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 100}
earth: {gravity: custom, custom_gravity: {equator_mps2: 9.78, sin2: 0.53, sin4: 0.0000232718, height_per_s2: -3.0876910891e-6}}
motion:
  - [1, 20, 0, 0]
