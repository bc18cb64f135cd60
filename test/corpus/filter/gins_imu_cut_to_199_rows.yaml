base: gins
truncate_lines: {file: imu.txt, lines: 199}
