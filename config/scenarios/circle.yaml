# Circle: accelerate to 10 m/s, enter a 6 deg/s circle (radius 95.5 m) with a
# linear yaw-rate ramp, drive one full circle, leave it the same way, stop.
name: circle
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 200}
motion:
  - [1, 30, 0, 0]      # static
  - [3, 20, 10, 0]     # speed to 10 m/s, trapezoidal acceleration
  - [1, 10, 0, 0]
  - [10, 4, 0, 6]      # yaw rate 0 -> 6 deg/s (turns 12 deg)
  - [8, 60, 6, 0]      # one full circle at 6 deg/s
  - [10, 4, 6, 0]      # yaw rate 6 -> 0 deg/s
  - [1, 10, 0, 0]
  - [3, 20, 0, 0]      # stop
  - [1, 10, 0, 0]
