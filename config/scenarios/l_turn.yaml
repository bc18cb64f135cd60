# L: straight north, one left turn of 90 deg, straight west, stop.
name: L
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 200}
motion:
  - [1, 30, 0, 0]
  - [3, 20, 10, 0]
  - [1, 30, 0, 0]
  - [7, 12, 0, -90]    # left 90 deg
  - [1, 30, 0, 0]
  - [3, 20, 0, 0]
  - [1, 10, 0, 0]
