seed: 5
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 100, grade: stim300}
gnss: {grade: mid, rate_hz: 5, lever_arm_m: [0.5, 0.0, -1.0]}
motion:
  - [1, 20, 0, 0]
  - [3, 10, 10, 0]
  - {turn: {duration_s: 10, angle_deg: 90}}
