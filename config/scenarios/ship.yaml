# Ship: 20 minutes at 6 m/s (about 12 knots) on the Yangtze, with slow course
# changes. Sway (roll/pitch/heave) is added by the vibration model.
name: ship
initial: {lat_deg: 30.6, lon_deg: 114.4, h_m: 0.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 45.0}
imu: {rate_hz: 100}
motion:
  - {uniform: {duration_s: 60}}
  - {speed_to: {duration_s: 120, speed_mps: 6}}
  - {uniform: {duration_s: 300}}
  - {turn: {duration_s: 90, angle_deg: 30}}
  - {uniform: {duration_s: 240}}
  - {turn: {duration_s: 120, angle_deg: -45}}
  - {uniform: {duration_s: 180}}
  - {speed_to: {duration_s: 90, speed_mps: 3}}
