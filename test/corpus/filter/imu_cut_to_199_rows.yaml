base: export
truncate_lines: {file: imu.csv, lines: 200}
