# an internal error (ValueError) before
base: export
write: {file: run.yaml, text: "imu_rate_hz: 50.0\nsegment_starts_s: [0, x, 3]\n"}
