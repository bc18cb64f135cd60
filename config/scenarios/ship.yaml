# Ship: 20 minutes at 6 m/s (about 12 knots) on the Yangtze, with slow course
# changes, rolling, pitching and heaving in a moderate swell (sway: part of the motion, so the
# truth rolls, pitches and heaves too).
name: ship
initial: {lat_deg: 30.6, lon_deg: 114.4, h_m: 0.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 45.0}
seed: 7
imu: {rate_hz: 100, grade: pos830}
gnss: {grade: mid, rate_hz: 1, lever_arm_m: [-2.0, 0.5, -8.0]}   # antenna on the mast
sway:
  roll: {amplitude_deg: 4.0, period_s: 9.0}
  pitch: {amplitude_deg: 1.5, period_s: 6.5, phase_deg: 40.0}
  heave: {amplitude_m: 0.6, period_s: 8.0}
motion:
  - {uniform: {duration_s: 60}}
  - {speed_to: {duration_s: 120, speed_mps: 6}}
  - {uniform: {duration_s: 300}}
  - {turn: {duration_s: 90, angle_deg: 30}}
  - {uniform: {duration_s: 240}}
  - {turn: {duration_s: 120, angle_deg: -45}}
  - {uniform: {duration_s: 180}}
  - {speed_to: {duration_s: 90, speed_mps: 3}}
