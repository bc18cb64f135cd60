# Vehicle: an urban drive of about 10 minutes, with stops at lights, turns at
# intersections, a lane change and a short climb over a bridge. The default
# scenario of the programs.
name: vehicle
initial: {lat_deg: 30.5284, lon_deg: 114.3557, h_m: 23.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
seed: 1
imu: {rate_hz: 200, grade: stim300}
# GNSS antenna on the roof: 0.8 m ahead of the IMU and 1.2 m above it (FRD lever arm).
gnss: {grade: mid, rate_hz: 10, lever_arm_m: [0.8, 0.0, -1.2]}
motion:
  - {uniform: {duration_s: 60}}                               # parked: alignment
  - {speed_to: {duration_s: 12, speed_mps: 12}}               # pull away
  - {uniform: {duration_s: 30}}
  - {speed_to: {duration_s: 5, speed_mps: 6}}                 # slow for the corner
  - {turn: {duration_s: 8, angle_deg: 90}}                    # right at the intersection
  - {speed_to: {duration_s: 8, speed_mps: 14}}
  - {uniform: {duration_s: 25}}
  - {sine_yaw_rate: {duration_s: 6, amplitude_dps: 4, period_s: 6}}  # lane change
  - {uniform: {duration_s: 20}}
  - {speed_to: {duration_s: 9, speed_mps: 0}}                 # red light
  - {uniform: {duration_s: 25}}
  - {speed_to: {duration_s: 10, speed_mps: 10}}
  - {turn: {duration_s: 10, angle_deg: -90}}                  # left at the next one
  - {speed_to: {duration_s: 6, speed_mps: 15}}
  - {pitch_change: {duration_s: 5, angle_deg: 4}}             # bridge ramp up
  - {uniform: {duration_s: 15}}
  - {pitch_change: {duration_s: 5, angle_deg: -8}}            # over the top
  - {uniform: {duration_s: 15}}
  - {pitch_change: {duration_s: 5, angle_deg: 4}}             # level again
  - {uniform: {duration_s: 40}}
  - {speed_to: {duration_s: 6, speed_mps: 7}}
  - {turn: {duration_s: 12, angle_deg: 135}}                  # sharp right
  - {speed_to: {duration_s: 8, speed_mps: 12}}
  - {uniform: {duration_s: 50}}
  - {linear_yaw_rate: {duration_s: 5, start_dps: 0, end_dps: -3}}  # long left bend
  - {yaw_rate: {duration_s: 20, rate_dps: -3}}
  - {linear_yaw_rate: {duration_s: 5, start_dps: -3, end_dps: 0}}
  - {uniform: {duration_s: 40}}
  - {speed_to: {duration_s: 10, speed_mps: 0}}                # park
  - {uniform: {duration_s: 30}}
