imu: {rate_hz: 100}
trajectory: {file: t.csv, rate_hz: 3}
