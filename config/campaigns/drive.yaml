# The campaign drive: 10 minutes of urban driving with turns at 200 Hz, a STIM300-class IMU and
# RTK-grade GNSS at 1 Hz with a 30 s outage every 2 minutes. The shipped campaigns and
# scripts/benchmark_campaign.py run it.
name: campaign_drive
initial: {lat_deg: 30.5284, lon_deg: 114.3557, h_m: 23.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 30.0}
seed: 1
imu: {rate_hz: 200, grade: stim300}
gnss: {grade: high, rate_hz: 1, lever_arm_m: [0.8, 0.0, -1.2],
       outage_pattern: {period_s: 120, duration_s: 30, first_start_s: 60}}
motion:
  - {uniform: {duration_s: 20}}                                   # parked
  - {speed_to: {duration_s: 15, speed_mps: 12}}
  - repeat:
      count: 4
      motion:                                                     # 140 s per lap
        - {uniform: {duration_s: 30}}
        - {speed_to: {duration_s: 5, speed_mps: 7}}
        - {turn: {duration_s: 10, angle_deg: 90}}
        - {speed_to: {duration_s: 8, speed_mps: 14}}
        - {uniform: {duration_s: 25}}
        - {sine_yaw_rate: {duration_s: 6, amplitude_dps: 4, period_s: 6}}   # lane change
        - {uniform: {duration_s: 20}}
        - {speed_to: {duration_s: 6, speed_mps: 7}}
        - {turn: {duration_s: 12, angle_deg: -90}}
        - {speed_to: {duration_s: 8, speed_mps: 12}}
        - {uniform: {duration_s: 10}}
  - {speed_to: {duration_s: 5, speed_mps: 0}}
