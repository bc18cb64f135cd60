# Aircraft: take-off roll, rotation, climb at 10 deg, level-off, acceleration
# to cruise, a coordinated 90 deg turn at 25 deg bank, cruise.
# Coordinated turn: yaw rate = g tan(bank) / v = 9.788 * tan(25 deg) / 120 = 2.179 deg/s
# (g at the turn's altitude, ~1.9 km); the lateral specific force is then ~0.
name: aircraft
initial: {lat_deg: 30.7838, lon_deg: 114.2081, h_m: 34.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 40.0}
imu: {rate_hz: 200}
motion:
  - {uniform: {duration_s: 30}}                           # lined up on the runway
  - {speed_to: {duration_s: 35, speed_mps: 75}}           # take-off roll
  - {pitch_to: {duration_s: 4, angle_deg: 10}}            # rotate and lift off
  - {uniform: {duration_s: 140}}                          # climb, ~13 m/s
  - {pitch_to: {duration_s: 8, angle_deg: 0}}             # level off
  - {speed_to: {duration_s: 30, speed_mps: 120}}          # accelerate to cruise
  - combined:                                             # roll into the turn
      duration_s: 6
      parts:
        - {roll_to: {angle_deg: 25}}
        - {linear_yaw_rate: {start_dps: 0, end_dps: 2.179}}
  - {yaw_rate: {duration_s: 35.3, rate_dps: 2.179}}       # 90 deg in all
  - combined:                                             # roll out
      duration_s: 6
      parts:
        - {roll_to: {angle_deg: 0}}
        - {linear_yaw_rate: {start_dps: 2.179, end_dps: 0}}
  - {uniform: {duration_s: 300}}                          # cruise
