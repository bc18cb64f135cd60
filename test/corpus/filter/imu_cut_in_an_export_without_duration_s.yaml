base: export
write: {file: run.yaml, text: "imu_rate_hz: 50\nimu_grade: stim300\ngnss_rate_hz: 5\n"}
truncate_lines: {file: imu.csv, lines: 200}
