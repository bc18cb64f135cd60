# Cross: four arms from a common start, each driven out 100 m, turned with a
# U-turn and driven back, then a right turn onto the next arm.
name: cross
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 200}
motion:
  - {uniform: {duration_s: 30}}
  - {speed_to: {duration_s: 10, speed_mps: 5}}
  - repeat:
      count: 4
      motion:
        - {uniform: {duration_s: 20}}              # out 100 m
        - {turn: {duration_s: 15, angle_deg: 180}}  # U-turn (right)
        - {uniform: {duration_s: 20}}              # back 100 m
        - {turn: {duration_s: 8, angle_deg: -90}}   # onto the next arm
  - {speed_to: {duration_s: 10, speed_mps: 0}}
  - {uniform: {duration_s: 10}}
