# Figure 8: a full right loop and a full left loop at 8 m/s; the yaw rate
# passes through zero smoothly where the loops meet.
name: figure-8
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 200}
motion:
  - {uniform: {duration_s: 30}}
  - {speed_to: {duration_s: 16, speed_mps: 8}}
  - repeat:
      count: 2
      motion:
        - {turn: {duration_s: 60, angle_deg: 360, ramp_fraction: 0.1}}
        - {turn: {duration_s: 60, angle_deg: -360, ramp_fraction: 0.1}}
  - {speed_to: {duration_s: 16, speed_mps: 0}}
  - {uniform: {duration_s: 10}}
