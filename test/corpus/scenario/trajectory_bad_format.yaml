imu: {rate_hz: 100}
trajectory: {file: t.csv, format: xlsx}
