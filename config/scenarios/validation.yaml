# Validation drive (thesis section 4.5): 33 minutes of driving with turns, lane changes and a bridge,
# GNSS (RTK grade) with a 60 s outage every 5 minutes. inssim_validate runs it with each IMU preset and
# the reference filter, as the thesis' tables 4-11..4-13 do with their own drive.
name: validation
initial: {lat_deg: 30.5284, lon_deg: 114.3557, h_m: 23.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 30.0}
seed: 1
imu: {rate_hz: 200, grade: stim300}
gnss: {grade: high, rate_hz: 1, lever_arm_m: [0.8, 0.0, -1.2],
       outage_pattern: {period_s: 300, duration_s: 60, first_start_s: 200}}
motion:
  - {uniform: {duration_s: 60}}                                   # parked
  - {speed_to: {duration_s: 15, speed_mps: 12}}
  - repeat:
      count: 6
      motion:                                                     # 315 s per pass
        - {uniform: {duration_s: 40}}
        - {speed_to: {duration_s: 5, speed_mps: 7}}
        - {turn: {duration_s: 10, angle_deg: 90}}
        - {speed_to: {duration_s: 8, speed_mps: 14}}
        - {uniform: {duration_s: 30}}
        - {sine_yaw_rate: {duration_s: 6, amplitude_dps: 4, period_s: 6}}   # lane change
        - {uniform: {duration_s: 25}}
        - {pitch_change: {duration_s: 5, angle_deg: 3}}           # bridge
        - {uniform: {duration_s: 10}}
        - {pitch_change: {duration_s: 5, angle_deg: -6}}
        - {uniform: {duration_s: 10}}
        - {pitch_change: {duration_s: 5, angle_deg: 3}}
        - {speed_to: {duration_s: 6, speed_mps: 7}}
        - {turn: {duration_s: 12, angle_deg: -90}}
        - {speed_to: {duration_s: 8, speed_mps: 12}}
        - {uniform: {duration_s: 40}}
        - {linear_yaw_rate: {duration_s: 5, start_dps: 0, end_dps: 3}}
        - {yaw_rate: {duration_s: 20, rate_dps: 3}}
        - {linear_yaw_rate: {duration_s: 5, start_dps: 3, end_dps: 0}}
        - {uniform: {duration_s: 20}}
        - {speed_to: {duration_s: 10, speed_mps: 12}}
        - {turn: {duration_s: 25, angle_deg: -150}}
  - {speed_to: {duration_s: 10, speed_mps: 0}}
  - {uniform: {duration_s: 20}}
