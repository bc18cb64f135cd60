seed: 1
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 100, grade: stim300}
gnss: {grade: mid, rate_hz: 5, lever_arm_m: [0.5, 0.0, -1.0]}
motion:
  - [1, 20, 0, 0]
  - [3, 10, 10, 0]
  - &r1 {repeat: {count: 10, motion: [[1, 1, 0, 0]]}}
  - &r2 {repeat: {count: 10, motion: [*r1]}}
  - &r3 {repeat: {count: 10, motion: [*r2]}}
  - &r4 {repeat: {count: 10, motion: [*r3]}}
  - &r5 {repeat: {count: 10, motion: [*r4]}}
  - &r6 {repeat: {count: 10, motion: [*r5]}}
  - &r7 {repeat: {count: 10, motion: [*r6]}}
