# a numpy overflow warning and a page before
base: export
write: {file: run.yaml, text: "imu_rate_hz: 50.0\ngnss_lever_arm_b_m: [1.0e300, 0, 0]\n"}
