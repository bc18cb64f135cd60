# an internal error (ValueError) before
base: export
write: {file: run.yaml, text: "imu_rate_hz: 50.0\nimu_mounting_rad: [1, 2]\n"}
