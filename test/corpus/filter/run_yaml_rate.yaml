base: export
write: {file: run.yaml, text: "imu_rate_hz: -5\n"}
