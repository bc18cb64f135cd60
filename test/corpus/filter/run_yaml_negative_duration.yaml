base: export
write: {file: run.yaml, text: "imu_rate_hz: 50\nimu_grade: stim300\nduration_s: -1\n"}
