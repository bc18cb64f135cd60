# an internal error (UFuncTypeError) before
base: export
write: {file: run.yaml, text: "imu_rate_hz: 50.0\ngnss_lever_arm_b_m: abc\n"}
