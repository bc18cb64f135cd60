# Projectile: launched from a rail at 30 deg elevation to 100 m/s, then
# drag-free ballistic flight for 10 s. In flight the accelerometers read
# almost nothing (free fall; what is left is Coriolis and the change of
# gravity with height), and the pitch follows the flight path.
# The rail exit is a real jump in specific force; it is reported.
name: projectile
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 30.0, yaw_deg: 0.0}
imu: {rate_hz: 1000}
motion:
  - {uniform: {duration_s: 2}}                            # on the launcher
  - {speed_to: {duration_s: 0.5, speed_mps: 100}}         # rail launch, ~27 g peak
  - {ballistic: {duration_s: 10}}
